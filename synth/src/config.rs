//! What defines a synthetic sequence: [`SynthConfig`] (the one configuration the `synthetic`
//! source, `sharpy synth export` and its manifest share), which hands, the camera's viewpoint, and
//! the photographs that texture randomized scenes.

use crate::depth_noise::DepthNoise;
use crate::sequences::Sequence;
use sharpy_geometry::Image;
use sharpy_hand::{NUM_BETAS, Side};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Which hands are in the picture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HandSet {
    /// The left hand only.
    Left,
    /// The right hand only.
    Right,
    /// Both, side by side (left hand on the image's right, as a person facing the camera).
    Both,
}

impl HandSet {
    /// The sides, left first (the order of the ground truth).
    pub fn sides(self) -> Vec<Side> {
        match self {
            HandSet::Left => vec![Side::Left],
            HandSet::Right => vec![Side::Right],
            HandSet::Both => vec![Side::Left, Side::Right],
        }
    }
}

sharpy_core::choice_names!(HandSet {
    Right => "right",
    Left => "left",
    Both => "both",
});

/// Where the camera sits in randomized frames (training data).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum View {
    /// Facing the person: hands upright in front of the camera at any turn, forearms below.
    #[default]
    ThirdPerson,
    /// On the person's head, pitched down 35–65° over a table just below the hands (it fills most
    /// of the view): the backs of the hands, fingers pointing away and up the image, wrists in its
    /// lower half, forearms leaving it at the bottom; the left hand on the image's left.
    Egocentric,
}

sharpy_core::choice_names!(View {
    ThirdPerson => "third_person",
    Egocentric => "egocentric",
});

/// Photographs to texture randomized scenes with (see [`load_photos`]); empty = procedural only.
#[derive(Clone, Default, PartialEq)]
pub struct Photos(pub Vec<Arc<Image<[u8; 3]>>>);

impl std::fmt::Debug for Photos {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Photos({} images)", self.0.len())
    }
}

/// Why [`load_photos`] failed: each variant names the folder or the photo.
#[derive(Debug, thiserror::Error)]
pub enum PhotoError {
    /// The folder cannot be listed.
    #[error("photo folder {}: {source}", dir.display())]
    Folder {
        /// The folder.
        dir: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The folder holds no `.png` file.
    #[error("photo folder {}: no .png files", dir.display())]
    Empty {
        /// The folder.
        dir: PathBuf,
    },
    /// A photo does not decode.
    #[error("photo {}: {source}", path.display())]
    Decode {
        /// The photo.
        path: PathBuf,
        /// What the decoder said.
        #[source]
        source: image::ImageError,
    },
    /// A photo's pixels do not make an image (a size the geometry crate refuses).
    #[error("photo {}: {source}", path.display())]
    Image {
        /// The photo.
        path: PathBuf,
        /// What the geometry crate said.
        #[source]
        source: sharpy_geometry::GeometryError,
    },
}

/// Loads every `.png` in `dir` (sorted by name, so a folder gives the same scenes every time) as
/// RGB photographs for [`SynthConfig::photos`]. Errors name the folder or the file.
pub fn load_photos(dir: &Path) -> Result<Photos, PhotoError> {
    let entries = std::fs::read_dir(dir).map_err(|source| PhotoError::Folder {
        dir: dir.to_path_buf(),
        source,
    })?;
    let mut paths: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(PhotoError::Empty {
            dir: dir.to_path_buf(),
        });
    }
    let mut out = Vec::new();
    for p in paths {
        let img = match image::open(&p) {
            Ok(img) => img.to_rgb8(),
            Err(source) => return Err(PhotoError::Decode { path: p, source }),
        };
        let (w, h) = img.dimensions();
        let px: Vec<[u8; 3]> = img.pixels().map(|q| q.0).collect();
        let image = Image::from_vec(w, h, px).map_err(|source| PhotoError::Image {
            path: p.clone(),
            source,
        })?;
        out.push(Arc::new(image));
    }
    Ok(Photos(out))
}

/// Everything that defines a synthetic sequence.
#[derive(Clone, Debug)]
pub struct SynthConfig {
    /// The scripted motion.
    pub sequence: Sequence,
    /// Number of frames (the script plays over all of them).
    pub frames: usize,
    /// Which hands.
    pub hands: HandSet,
    /// Distance of the wrist from the camera (m).
    pub distance: f64,
    /// Image width (px); intrinsics are the VGA camera scaled to it.
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Seed of everything random (shape, random keys, scene, noise).
    pub seed: u64,
    /// Shape β.
    pub betas: [f64; NUM_BETAS],
    /// Draw β from N(0, 0.8²) (clamped to ±2) instead of `betas`.
    pub random_shape: bool,
    /// Apply the sensor model (depth noise, edges, dropout; colour noise). Off: ideal depth, mm.
    pub noise: bool,
    /// Depth sensor parameters (when `noise`).
    pub depth_noise: DepthNoise,
    /// Frame rate (timestamps, wobble speed).
    pub fps: f64,
    /// Skin tone, 0 (light) – 1 (dark).
    pub skin_tone: f64,
    /// Draw a forearm below each wrist.
    pub forearm: bool,
    /// Per frame: a fresh random hand configuration and scene (training data), ignoring the script.
    pub randomize: bool,
    /// The camera's viewpoint in randomized frames.
    pub view: View,
    /// Photographs that texture the wall, table and clutter of randomized frames, each with some
    /// probability; empty = procedural textures only.
    pub photos: Photos,
    /// Share (0–1) of the two-hand randomized frames in which one hand is placed partly in front
    /// of the other (hand–hand occlusion: the hand behind shows anything from most of itself to a
    /// sliver, on either side of the front one, arms crossed or not). 0 leaves every frame as it
    /// was without the option.
    pub occlusion: f64,
    /// Share (0–1) of the hands of randomized frames that do not hold a ball and make a closing or
    /// closed fist instead of a random pose. 0 leaves every frame as it was without the option.
    pub fists: f64,
    /// Share (0–1) of the hands of third-person randomized frames turned by up to 180° about a
    /// random axis (edge-on, the back to the camera: any view) instead of up to 80°. 0 leaves
    /// every frame as it was without the option.
    pub wide_turns: f64,
    /// Share (0–1) of the hands of randomized frames that neither hold a ball nor make a fist
    /// and bend their fingers back (hyperextended MCP and DIP joints, as the `hyperextension`
    /// sequence does). 0 leaves every frame as it was without the option.
    pub hyperextension: f64,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            sequence: Sequence::Tour,
            frames: 120,
            hands: HandSet::Right,
            distance: 0.5,
            width: 640,
            height: 480,
            seed: 0,
            betas: [0.0; NUM_BETAS],
            random_shape: false,
            noise: true,
            depth_noise: DepthNoise::default(),
            fps: 30.0,
            skin_tone: 0.3,
            forearm: true,
            randomize: false,
            view: View::ThirdPerson,
            photos: Photos::default(),
            occlusion: 0.0,
            fists: 0.0,
            wide_turns: 0.0,
            hyperextension: 0.0,
        }
    }
}
