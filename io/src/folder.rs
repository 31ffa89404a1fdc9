//! H2O-style recording folders (`rgb/`, `depth/`, `cam_intrinsics.txt`, optional `hand_pose/`):
//! the `folder` source reads one frame at a time through [`H2oFolder`]. Other datasets' file
//! names (`color/color_0000.jpeg` beside `depth/depth_0000.png`) are read through a
//! [`FolderLayout`] of [`FramePattern`]s; colour may be PNG or JPEG.
//!
//! Layout, per frame number `n` written with six digits (`000042`):
//! - `rgb/n.png`: 8-bit RGB colour; `depth/n.png`: 16-bit depth in mm, registered to colour.
//! - `cam_intrinsics.txt` (once): `fx fy cx cy width height`.
//! - `calibration.json` (optional, in place of `cam_intrinsics.txt`): the depth is then the depth
//!   camera's own, of its own size and units, and is registered onto the colour camera's grid as
//!   it is read (`crate::calibration` has the format; `sharpy_geometry::register` the method).
//! - `hand_pose/n.txt` (optional): H2O's 3D hand joints, 128 numbers: for the left then the right
//!   hand a validity flag (0 = not annotated) followed by 21 × (x, y, z) in metres, camera frame.
//!   H2O's joints are produced by manopth from its MANO fits, so they come in manopth's order
//!   (wrist; thumb, index, middle, ring, pinky, each base to tip), the order sharpy uses: no
//!   conversion. Pose and shape parameters are not in this file: they are left empty.
//! - `timestamps.txt` (optional, not part of H2O): one integer per line, line `n` holding frame
//!   `n`'s capture time in ns. Without it a frame's time is `n × 33 333 333` ns (30 Hz).

use crate::calibration::{DepthRegistration, read_calibration};
use crate::error::{IoError, IoResult};
use crate::png::{read_color_image, read_depth_png};
use sharpy_geometry::{Image, Intrinsics};
use sharpy_hand::{NUM_KEYPOINTS, Side};
use sharpy_messages::{GroundTruth, HandTruth};
use std::path::{Path, PathBuf};

/// Frame period assumed when a folder has no `timestamps.txt` (30 Hz, H2O's rate).
pub const DEFAULT_FRAME_PERIOD_NS: u64 = 33_333_333;

/// Numbers per hand in an H2O `hand_pose` file: validity flag + 21 × 3 coordinates.
const H2O_HAND_LEN: usize = 1 + 21 * 3;

/// An opened recording folder: intrinsics, the frame numbers present and optional timestamps.
#[derive(Clone, Debug)]
pub struct H2oFolder {
    root: PathBuf,
    intrinsics: Intrinsics,
    numbers: Vec<u64>,
    timestamps: Option<Vec<u64>>,
    /// With `calibration.json`: the depth camera's registration onto the colour grid.
    registration: Option<DepthRegistration>,
    layout: FolderLayout,
}

/// One frame of a folder recording, before it becomes a pipeline `Frame`.
#[derive(Clone, Debug, PartialEq)]
pub struct FolderFrame {
    /// The file number (`rgb/000042.png` → 42).
    pub number: u64,
    /// Capture time, ns.
    pub timestamp_ns: u64,
    /// Colour image.
    pub color: Image<[u8; 3]>,
    /// Depth image, mm.
    pub depth: Image<u16>,
    /// Ground truth from `hand_pose/`, when the folder has it for this frame.
    pub ground_truth: Option<GroundTruth>,
}

impl H2oFolder {
    /// Opens an H2O folder: [`Self::open_with`] the default layout.
    pub fn open(root: impl AsRef<Path>) -> IoResult<Self> {
        Self::open_with(root, FolderLayout::default())
    }

    /// Opens a folder: reads the intrinsics (or the calibration) and lists the colour files
    /// (sorted by number). Files the colour pattern does not write are ignored.
    pub fn open_with(root: impl AsRef<Path>, layout: FolderLayout) -> IoResult<Self> {
        let root = root.as_ref().to_path_buf();
        let calibration = root.join("calibration.json");
        let (intrinsics, registration) = if calibration.exists() {
            let rig = read_calibration(&calibration)?;
            let reg = DepthRegistration::new(&rig).map_err(|source| IoError::Registration {
                path: calibration.clone(),
                context: "the cameras cannot be registered".into(),
                source,
            })?;
            (rig.color, Some(reg))
        } else {
            (read_intrinsics(&root.join("cam_intrinsics.txt"))?, None)
        };
        let rgb = layout.color.dir(&root);
        let entries = std::fs::read_dir(&rgb).map_err(|e| IoError::io(&rgb, e))?;
        let mut numbers = Vec::new();
        for entry in entries {
            let entry = entry.map_err(|e| IoError::io(&rgb, e))?;
            let name = entry.file_name();
            if let Some(n) = name.to_str().and_then(|name| layout.color.number_of(name)) {
                numbers.push(n);
            }
        }
        numbers.sort_unstable();
        if numbers.is_empty() {
            return Err(IoError::format(
                &rgb,
                format!("no frames: expected files like {}", layout.color.file_name(0)),
            ));
        }
        let ts_path = root.join("timestamps.txt");
        let timestamps = if ts_path.exists() {
            Some(read_timestamps(&ts_path)?)
        } else {
            None
        };
        Ok(Self {
            root,
            intrinsics,
            numbers,
            timestamps,
            registration,
            layout,
        })
    }

    /// The folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Camera intrinsics of every frame.
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    /// Frame numbers present in `rgb/`, ascending.
    pub fn numbers(&self) -> &[u64] {
        &self.numbers
    }

    /// The frame numbers selected by `start ≤ n`, `n < stop` (`None`: to the end), then every
    /// `step`-th of those (step 0 is taken as 1).
    pub fn select(&self, start: u64, stop: Option<u64>, step: usize) -> Vec<u64> {
        self.numbers
            .iter()
            .copied()
            .filter(|&n| n >= start && stop.is_none_or(|s| n < s))
            .step_by(step.max(1))
            .collect()
    }

    /// Path of frame `number` in subfolder `dir` with extension `ext`.
    pub fn frame_path(&self, dir: &str, number: u64, ext: &str) -> PathBuf {
        self.root.join(dir).join(format!("{number:06}.{ext}"))
    }

    /// Reads frame `number`: both images, checked against each other and the intrinsics, and
    /// the hand poses when `hand_pose/` has this frame.
    pub fn read(&self, number: u64) -> IoResult<FolderFrame> {
        self.read_with(number, false)
    }

    /// [`Self::read`], with the colour and the depth PNG decoded on two threads when `parallel`
    /// (the same frame either way; an error names the colour file first, as in turn).
    pub fn read_with(&self, number: u64, parallel: bool) -> IoResult<FolderFrame> {
        let rgb_path = self.layout.color.path(&self.root, number);
        let depth_path = self.layout.depth.path(&self.root, number);
        let (color, depth) = sharpy_core::join::join(
            parallel,
            || read_color_image(&rgb_path),
            || read_depth_png(&depth_path),
        );
        let (color, depth) = (color?, depth?);
        let k = self.intrinsics;
        if color.size() != (k.width, k.height) {
            return Err(IoError::format(
                &rgb_path,
                format!(
                    "image is {}×{} but cam_intrinsics.txt says {}×{}",
                    color.width(),
                    color.height(),
                    k.width,
                    k.height
                ),
            ));
        }
        let depth = match &self.registration {
            Some(reg) => reg.apply(depth).map_err(|source| IoError::DepthRegistration {
                path: depth_path.clone(),
                source,
            })?,
            None => depth,
        };
        if depth.size() != color.size() {
            return Err(IoError::format(
                &depth_path,
                format!(
                    "depth is {}×{} but colour {} is {}×{} (depth must be registered to colour)",
                    depth.width(),
                    depth.height(),
                    rgb_path.display(),
                    color.width(),
                    color.height()
                ),
            ));
        }
        let pose_path = self.frame_path("hand_pose", number, "txt");
        let ground_truth = if pose_path.exists() {
            Some(read_h2o_hand_pose(&pose_path)?)
        } else {
            None
        };
        let timestamp_ns = match &self.timestamps {
            Some(ts) => *usize::try_from(number)
                .ok()
                .and_then(|i| ts.get(i))
                .ok_or_else(|| {
                    IoError::format(
                        self.root.join("timestamps.txt"),
                        format!("no line for frame {number} ({} lines)", ts.len()),
                    )
                })?,
            None => number.saturating_mul(DEFAULT_FRAME_PERIOD_NS),
        };
        Ok(FolderFrame {
            number,
            timestamp_ns,
            color,
            depth,
            ground_truth,
        })
    }
}

/// A file pattern that [`FramePattern::parse`] refuses: the pattern and what is wrong with it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("file pattern {pattern:?}: {problem} (e.g. \"rgb/{{n:06}}.png\")")]
pub struct PatternError {
    /// The pattern as given.
    pub pattern: String,
    /// What is wrong with it.
    pub problem: PatternProblem,
}

/// What is wrong with a file pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PatternProblem {
    /// A placeholder in a folder name.
    #[error("the number goes in the file name, not in a folder")]
    NumberInFolder,
    /// An absolute path or one with `..`.
    #[error("must stay inside the recording folder")]
    OutsideFolder,
    /// No `{` at all.
    #[error("no {{n}} placeholder")]
    NoPlaceholder,
    /// A `{` without its `}`.
    #[error("an unclosed {{")]
    Unclosed,
    /// More than one placeholder.
    #[error("one placeholder only")]
    TwoPlaceholders,
    /// A placeholder other than `{n}` or `{n:0W}`.
    #[error("the placeholder is {{n}} or {{n:0W}} with W from 1 to 20")]
    BadPlaceholder,
    /// Nothing after the number.
    #[error("no extension after the number")]
    NoExtension,
}

/// Where a folder keeps each frame's file: a path relative to the folder with one number
/// placeholder in the file name, `{n}` (the number as it is) or `{n:0W}` (zero-padded to W
/// digits), e.g. `rgb/{n:06}.png` or `color/color_{n:04}.jpeg`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FramePattern {
    dir: PathBuf,
    prefix: String,
    width: usize,
    suffix: String,
}

impl FramePattern {
    /// Parses a pattern; the error says what is wrong with it.
    pub fn parse(pattern: &str) -> Result<Self, PatternError> {
        let bad = |problem| PatternError {
            pattern: pattern.to_string(),
            problem,
        };
        let (dir, name) = match pattern.rsplit_once('/') {
            Some((d, n)) => (d, n),
            None => ("", pattern),
        };
        if dir.contains('{') || dir.contains('}') {
            return Err(bad(PatternProblem::NumberInFolder));
        }
        if Path::new(dir)
            .components()
            .any(|c| matches!(c, std::path::Component::ParentDir))
            || dir.starts_with('/')
        {
            return Err(bad(PatternProblem::OutsideFolder));
        }
        let Some((prefix, rest)) = name.split_once('{') else {
            return Err(bad(PatternProblem::NoPlaceholder));
        };
        let Some((spec, suffix)) = rest.split_once('}') else {
            return Err(bad(PatternProblem::Unclosed));
        };
        if suffix.contains('{') || suffix.contains('}') {
            return Err(bad(PatternProblem::TwoPlaceholders));
        }
        let width = match spec {
            "n" => 0,
            _ => match spec.strip_prefix("n:0").map(str::parse::<usize>) {
                Some(Ok(w)) if (1..=20).contains(&w) => w,
                _ => return Err(bad(PatternProblem::BadPlaceholder)),
            },
        };
        if suffix.is_empty() {
            return Err(bad(PatternProblem::NoExtension));
        }
        Ok(Self {
            dir: PathBuf::from(dir),
            prefix: prefix.to_string(),
            width,
            suffix: suffix.to_string(),
        })
    }

    /// The file name of frame `n`.
    pub fn file_name(&self, n: u64) -> String {
        format!("{}{n:0width$}{}", self.prefix, self.suffix, width = self.width)
    }

    /// Frame `n`'s file under `root`.
    pub fn path(&self, root: &Path, n: u64) -> PathBuf {
        root.join(&self.dir).join(self.file_name(n))
    }

    /// The frame number a file name stands for; `None` for a name the pattern does not write.
    pub fn number_of(&self, name: &str) -> Option<u64> {
        let digits = name.strip_prefix(&self.prefix)?.strip_suffix(&self.suffix)?;
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let n = digits.parse().ok()?;
        (self.file_name(n) == name).then_some(n)
    }

    /// The folder under `root` the files are in.
    pub fn dir(&self, root: &Path) -> PathBuf {
        root.join(&self.dir)
    }
}

/// Where a folder's colour and depth files are: H2O's `rgb/{n:06}.png` and `depth/{n:06}.png`
/// by default.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FolderLayout {
    /// The colour images (PNG or JPEG).
    pub color: FramePattern,
    /// The depth images (16-bit PNG).
    pub depth: FramePattern,
}

/// H2O's colour file pattern.
pub const H2O_COLOR_PATTERN: &str = "rgb/{n:06}.png";
/// H2O's depth file pattern.
pub const H2O_DEPTH_PATTERN: &str = "depth/{n:06}.png";

impl Default for FolderLayout {
    fn default() -> Self {
        Self {
            color: FramePattern::parse(H2O_COLOR_PATTERN).expect("H2O's colour pattern parses"),
            depth: FramePattern::parse(H2O_DEPTH_PATTERN).expect("H2O's depth pattern parses"),
        }
    }
}

fn read_text(path: &Path) -> IoResult<String> {
    std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))
}

/// Parses whitespace-separated reals, naming the file and the position of a bad one.
fn parse_numbers(path: &Path, text: &str) -> IoResult<Vec<f64>> {
    text.split_whitespace()
        .enumerate()
        .map(|(i, tok)| match tok.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(IoError::format(
                path,
                format!("number {} is {tok:?}, not a finite number", i + 1),
            )),
        })
        .collect()
}

/// Reads `cam_intrinsics.txt`: `fx fy cx cy width height` (width and height whole numbers).
pub fn read_intrinsics(path: &Path) -> IoResult<Intrinsics> {
    let v = parse_numbers(path, &read_text(path)?)?;
    let [fx, fy, cx, cy, w, h] = v[..] else {
        return Err(IoError::format(
            path,
            format!(
                "expected 6 numbers \"fx fy cx cy width height\", found {}",
                v.len()
            ),
        ));
    };
    let size = |name: &str, x: f64| -> IoResult<u32> {
        if x.fract() == 0.0 && x >= 1.0 && x <= u32::MAX as f64 {
            Ok(x as u32)
        } else {
            Err(IoError::format(
                path,
                format!("{name} must be a positive whole number of pixels, found {x}"),
            ))
        }
    };
    Intrinsics::new(fx, fy, cx, cy, size("width", w)?, size("height", h)?)
        .map_err(|e| IoError::format(path, e.to_string()))
}

fn read_timestamps(path: &Path) -> IoResult<Vec<u64>> {
    read_text(path)?
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            l.trim().parse::<u64>().map_err(|_| {
                IoError::format(
                    path,
                    format!("line {}: {:?} is not a whole number of ns", i + 1, l.trim()),
                )
            })
        })
        .collect()
}

/// Reads an H2O `hand_pose/n.txt` file: 2 × (flag + 63 coordinates), left hand first. Hands with
/// flag 0 are left out; pose and shape parameters are unknown (empty).
pub fn read_h2o_hand_pose(path: &Path) -> IoResult<GroundTruth> {
    let v = parse_numbers(path, &read_text(path)?)?;
    if v.len() != 2 * H2O_HAND_LEN {
        return Err(IoError::format(
            path,
            format!(
                "expected {} numbers (left, right: validity flag + 21 × 3 joints), found {}",
                2 * H2O_HAND_LEN,
                v.len()
            ),
        ));
    }
    let mut hands = Vec::new();
    for (side, chunk) in [Side::Left, Side::Right]
        .into_iter()
        .zip(v.chunks_exact(H2O_HAND_LEN))
    {
        let Some((&flag, coords)) = chunk.split_first() else {
            continue;
        };
        if flag == 0.0 {
            continue;
        }
        let mut keypoints = [[0.0; 3]; NUM_KEYPOINTS];
        for (kp, xyz) in keypoints.iter_mut().zip(coords.chunks_exact(3)) {
            kp.copy_from_slice(xyz);
        }
        hands.push(HandTruth {
            side,
            pose: None,
            keypoints,
            segment_visible: None,
        });
    }
    Ok(GroundTruth {
        hands,
        ..GroundTruth::default()
    })
}

/// Writes a folder recording (the inverse of [`H2oFolder`]): for tests, fixtures and exporting
/// other sources. `frames` are written under their `number`; ground truth as H2O hand poses.
pub fn write_h2o_folder(root: &Path, intrinsics: &Intrinsics, frames: &[FolderFrame]) -> IoResult<()> {
    for dir in ["rgb", "depth", "hand_pose"] {
        let d = root.join(dir);
        std::fs::create_dir_all(&d).map_err(|e| IoError::io(&d, e))?;
    }
    let k = intrinsics;
    let kpath = root.join("cam_intrinsics.txt");
    std::fs::write(
        &kpath,
        format!("{} {} {} {} {} {}\n", k.fx, k.fy, k.cx, k.cy, k.width, k.height),
    )
    .map_err(|e| IoError::io(&kpath, e))?;
    for f in frames {
        let n = f.number;
        crate::png::write_color_png(&root.join("rgb").join(format!("{n:06}.png")), &f.color)?;
        crate::png::write_depth_png(&root.join("depth").join(format!("{n:06}.png")), &f.depth)?;
        if let Some(gt) = &f.ground_truth {
            let mut words = Vec::with_capacity(2 * H2O_HAND_LEN);
            for side in [Side::Left, Side::Right] {
                match gt.hands.iter().find(|h| h.side == side) {
                    Some(h) => {
                        words.push("1".to_string());
                        words.extend(h.keypoints.iter().flatten().map(|x| format!("{x}")));
                    }
                    None => words.extend(std::iter::repeat_n("0".to_string(), H2O_HAND_LEN)),
                }
            }
            let p = root.join("hand_pose").join(format!("{n:06}.txt"));
            std::fs::write(&p, words.join(" ") + "\n").map_err(|e| IoError::io(&p, e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod pattern_tests {
    use super::*;

    #[test]
    fn patterns_write_and_read_back_frame_numbers() {
        let p = FramePattern::parse("color/color_{n:04}.jpeg").unwrap();
        assert_eq!(p.file_name(7), "color_0007.jpeg");
        assert_eq!(p.path(Path::new("/r"), 12), Path::new("/r/color/color_0012.jpeg"));
        assert_eq!(p.number_of("color_0012.jpeg"), Some(12));
        assert_eq!(p.number_of("color_12.jpeg"), None, "not the pattern's padding");
        assert_eq!(p.number_of("depth_0012.jpeg"), None);
        assert_eq!(p.number_of("color_0012.png"), None);
        let bare = FramePattern::parse("{n}.png").unwrap();
        assert_eq!(
            (bare.file_name(42), bare.number_of("42.png")),
            ("42.png".to_string(), Some(42))
        );
        assert_eq!(bare.number_of("042.png"), None);
    }

    #[test]
    fn bad_patterns_say_what_is_wrong() {
        for (pattern, expect) in [
            ("rgb/frame.png", "no {n} placeholder"),
            ("rgb_{n}/x.png", "not in a folder"),
            ("../rgb/{n}.png", "inside the recording folder"),
            ("rgb/{n:6}.png", "{n:0W}"),
            ("rgb/{n}_{n}.png", "one placeholder"),
            ("rgb/{n}", "no extension"),
            ("rgb/{n.png", "unclosed"),
        ] {
            let e = FramePattern::parse(pattern).unwrap_err().to_string();
            assert!(e.contains(expect) && e.contains(pattern), "{pattern}: {e}");
        }
    }
}
