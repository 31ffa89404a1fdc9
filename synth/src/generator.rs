//! The synthetic frame generator as a library: the per-frame pipeline choreography → placement →
//! skinning → render → sensor model → Frame, for one [`SynthConfig`].
//!
//! The `synthetic` node and `sharpy synth export` both drive it; it knows nothing of the runtime.

use crate::config::{SynthConfig, View};
use crate::depth_camera::{SceneView, render_depth_camera};
use crate::depth_noise::sensor_depth;
use crate::placement::{
    base_rotation, egocentric_placement, forearm_mesh, held_box, random_turn, table_scene,
};
use crate::render::{AssetError, HandAsset, Layers, Light, PosedHand, render_layers, skin_albedo};
use crate::rng::{GaussTable, Rng};
use crate::scene::{Background, SceneStyle, render_background};
use crate::sequences::{Choreography, Motion, Sequence, random_motion};
use sharpy_core::vec3::{mat_mul, mat_vec};
use sharpy_geometry::{GeometryError, Image, Intrinsics, Rasterizer};
use sharpy_hand::anatomical::AnatomicalError;
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::rotation::{log_rotation, rodrigues};
use sharpy_hand::{HandModel, HandParams, NUM_BETAS, Side};
use sharpy_messages::{Frame, GroundTruth, HandTruth, PoseAndShape};
use std::sync::Arc;

/// Why a generator could not be built or a frame not rendered.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The camera or rendering failed (bad size, intrinsics).
    #[error("rendering: {0}")]
    Geometry(#[from] GeometryError),
    /// A hand model is unusable.
    #[error(transparent)]
    Asset(#[from] AssetError),
    /// A pose could not be converted (degenerate model axes).
    #[error("pose: {0}")]
    Pose(#[source] AnatomicalError),
}

/// The prepared hand models, left and right (shared between generators).
#[derive(Clone, Debug)]
pub struct Assets {
    left: HandAsset,
    right: HandAsset,
}

impl Assets {
    /// The built-in hands.
    pub fn builtin() -> Result<Self, SynthError> {
        Self::from_models(builtin_hand(Side::Left), builtin_hand(Side::Right))
    }

    /// From a left and a right model.
    pub fn from_models(left: HandModel, right: HandModel) -> Result<Self, SynthError> {
        Ok(Assets {
            left: HandAsset::new(left)?,
            right: HandAsset::new(right)?,
        })
    }

    /// The asset of a side.
    pub fn get(&self, side: Side) -> &HandAsset {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }
}

/// One hand of one frame: parameters and props.
#[derive(Clone, Debug)]
struct HandSpec {
    side: Side,
    params: HandParams,
    /// Ball centre (m, camera) and radius.
    ball: Option<([f64; 3], f64)>,
    skin: [f32; 3],
}

/// Stream purposes of [`Rng::stream`].
const SHAPE: u64 = 1;
const DEPTH: u64 = 2;
const COLOR: u64 = 3;
const RANDOM: u64 = 4;
pub(crate) const TABLE: u64 = 5;
const PROP: u64 = 6;
const OCCLUSION: u64 = 7;
const FIST: u64 = 8;
const WIDE_TURN: u64 = 9;
const HYPEREXTENSION: u64 = 10;

/// The largest turn of a randomized hand (rad, about a random axis from the palm-to-camera
/// orientation); [`SynthConfig::wide_turns`] of them go up to π instead.
const MAX_TURN: f64 = 1.4;

/// Generates the frames of one configuration.
pub struct Generator {
    cfg: SynthConfig,
    intr: Intrinsics,
    assets: Arc<Assets>,
    choreo: Vec<Choreography>,
    betas: [f64; NUM_BETAS],
    style: SceneStyle,
    background: Background,
    raster: Rasterizer,
    gauss: GaussTable,
}

impl Generator {
    /// A generator with the built-in hands.
    pub fn new(cfg: SynthConfig) -> Result<Self, SynthError> {
        Self::with_assets(cfg, Arc::new(Assets::builtin()?))
    }

    /// A generator with prepared models.
    pub fn with_assets(cfg: SynthConfig, assets: Arc<Assets>) -> Result<Self, SynthError> {
        let intr = Intrinsics::default_vga().scaled(cfg.width, cfg.height)?;
        let sides = cfg.hands.sides();
        let choreo = (0..sides.len())
            .map(|k| Choreography::new(cfg.sequence, cfg.frames, cfg.fps, cfg.seed, k as u64))
            .collect();
        let betas = if cfg.random_shape {
            random_betas(&mut Rng::stream(cfg.seed, SHAPE, 0))
        } else {
            cfg.betas
        };
        let style = SceneStyle::new(cfg.seed, cfg.randomize);
        let background = render_background(&style, &intr)?;
        Ok(Generator {
            cfg,
            intr,
            assets,
            choreo,
            betas,
            style,
            background,
            raster: Rasterizer::default(),
            gauss: GaussTable::new(),
        })
    }

    /// The camera.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intr
    }

    /// The configuration.
    pub fn config(&self) -> &SynthConfig {
        &self.cfg
    }

    /// The shape used (after `random_shape`).
    pub fn betas(&self) -> [f64; NUM_BETAS] {
        self.betas
    }

    /// Wrist home position of hand `k` of `n` (m, camera frame): centred, or side by side.
    fn home(&self, side: Side, n: usize) -> [f64; 3] {
        let x = match (n, side) {
            (1, _) => 0.0,
            // A person facing the camera: the right hand appears on the image's left.
            (_, Side::Right) => -0.12,
            (_, Side::Left) => 0.12,
        };
        [x, 0.085, self.cfg.distance]
    }

    /// The hands of a scripted frame.
    fn scripted(&self, index: usize) -> Vec<HandSpec> {
        let sides = self.cfg.hands.sides();
        let skin = skin_albedo(self.cfg.skin_tone);
        sides
            .iter()
            .enumerate()
            .map(|(k, &side)| {
                let mut m = self.choreo.get(k).map_or_else(
                    || Choreography::new(Sequence::Random, 1, 30.0, 0, 0).at(0),
                    |c| c.at(index),
                );
                if side == Side::Left {
                    // The left hand plays the mirror image (x → −x) of the script: a rotation ω
                    // mirrors to (ωx, −ωy, −ωz), so both hands pronate and supinate alike.
                    m.turn = [m.turn[0], -m.turn[1], -m.turn[2]];
                    m.offset[0] = -m.offset[0];
                }
                let home = self.home(side, sides.len());
                self.place(side, &m, home, self.betas, skin)
            })
            .collect()
    }

    /// A fresh random frame (training data): one or two hands, any shape, pose, turn, distance,
    /// skin tone; the hands may overlap.
    fn randomized(&self, index: usize) -> Vec<HandSpec> {
        let mut rng = Rng::stream(self.cfg.seed, RANDOM, index as u64);
        let sides = match rng.below(4) {
            0 => vec![Side::Left],
            1 => vec![Side::Right],
            _ => vec![Side::Left, Side::Right],
        };
        let n = sides.len();
        let mut out = Vec::new();
        for &side in &sides {
            let mut m: Motion = random_motion(&mut rng);
            // Larger turns than most of the tracking sequences'.
            m.turn = random_turn(&mut rng, MAX_TURN);
            if self.cfg.wide_turns > 0.0 {
                // Its own stream (per hand), so that frames without wide turns stay as they were.
                let mut trng = Rng::stream(self.cfg.seed, WIDE_TURN, 2 * index as u64 + out.len() as u64);
                if trng.uniform() < self.cfg.wide_turns {
                    m.turn = random_turn(&mut trng, std::f64::consts::PI);
                }
            }
            let z = rng.range(0.3, 0.85);
            // Two hands close enough to occlude each other now and then.
            let spread = if n == 2 { rng.range(0.03, 0.14) } else { 0.0 };
            let x = match side {
                Side::Right => -spread,
                Side::Left => spread,
            } + rng.range(-0.12, 0.12) * z;
            let mut home = [x, rng.range(-0.02, 0.12), z];
            if self.cfg.view == View::Egocentric {
                (m.turn, home) = egocentric_placement(&mut rng, side, n);
            }
            m.offset = [0.0; 3];
            let betas = random_betas(&mut rng);
            let skin = skin_albedo(rng.uniform());
            if rng.below(5) == 0 {
                m.theta = crate::sequences::grasp();
                m.ball = 1.0;
            } else {
                let hand = 2 * index as u64 + out.len() as u64;
                let mut fisted = false;
                if self.cfg.fists > 0.0 {
                    // Its own stream (per hand), so that frames without fists stay as they were.
                    let mut frng = Rng::stream(self.cfg.seed, FIST, hand);
                    if frng.uniform() < self.cfg.fists {
                        m.theta = crate::sequences::random_fist(&mut frng);
                        fisted = true;
                    }
                }
                if !fisted && self.cfg.hyperextension > 0.0 {
                    // Its own stream too: frames without the option stay as they were.
                    let mut hrng = Rng::stream(self.cfg.seed, HYPEREXTENSION, hand);
                    if hrng.uniform() < self.cfg.hyperextension {
                        m.theta = crate::sequences::random_hyperextension(&mut hrng);
                    }
                }
            }
            out.push(self.place(side, &m, home, betas, skin));
        }
        if n == 2 && self.cfg.view == View::ThirdPerson && self.cfg.occlusion > 0.0 {
            // Its own stream, so that frames without occlusion stay as they were.
            let mut orng = Rng::stream(self.cfg.seed, OCCLUSION, index as u64);
            if orng.uniform() < self.cfg.occlusion {
                self.occlude(&mut orng, &mut out);
            }
        }
        if self.cfg.view == View::Egocentric
            && let [first, second] = &mut out[..]
        {
            // One person's two hands: one skin.
            second.skin = first.skin;
        }
        out
    }

    /// Moves one of two posed hands partly in front of the other: 3–15 cm nearer the camera, its
    /// wrist beside the other's so that the front hand covers part of the one behind (which part
    /// and how much vary with the offset and both poses). Both get one skin, a person's two hands,
    /// so that colour does not tell them apart.
    fn occlude(&self, rng: &mut Rng, hands: &mut [HandSpec]) {
        let [a, b] = hands else { return };
        let (front, back) = if rng.below(2) == 0 { (a, b) } else { (b, a) };
        front.skin = back.skin;
        let back_wrist = wrist_of(&self.assets, back);
        // Not nearer than 25 cm, where a depth camera stops measuring.
        let z = (back_wrist[2] - rng.range(0.03, 0.15)).max(0.25);
        // Up to about a hand's width either way (so the arms cross in half of the frames) and a
        // little up or down, scaled with the distance as the image footprint is.
        let scale = z / back_wrist[2];
        let target = [
            back_wrist[0] * scale + rng.range(-0.09, 0.09) * scale,
            back_wrist[1] * scale + rng.range(-0.05, 0.05) * scale,
            z,
        ];
        let now = wrist_of(&self.assets, front);
        for a in 0..3 {
            front.params.trans[a] += target[a] - now[a];
        }
        if let Some((c, _)) = &mut front.ball {
            for a in 0..3 {
                c[a] += target[a] - now[a];
            }
        }
    }

    /// Camera-frame parameters of a hand whose wrist is at `home` + the motion's offset.
    fn place(
        &self,
        side: Side,
        m: &Motion,
        home: [f64; 3],
        betas: [f64; NUM_BETAS],
        skin: [f32; 3],
    ) -> HandSpec {
        let rot = mat_mul(&rodrigues(m.turn), &base_rotation());
        let wrist = [0, 1, 2].map(|a| home[a] + m.offset[a]);
        let j0 = self.assets.get(side).skinner.rest_joints(&betas)[0];
        let trans = [0, 1, 2].map(|a| wrist[a] - j0[a]);
        let ball = (m.ball > 0.05).then(|| {
            let r = 0.036 * m.ball;
            // In front of the palm (−y in the hand frame), between the palm centre and the fingers.
            let local = [-0.075, -(0.014 + r), 0.0];
            let c = mat_vec(&rot, local);
            ([0, 1, 2].map(|a| wrist[a] + c[a]), r)
        });
        HandSpec {
            side,
            params: HandParams {
                rot: log_rotation(&rot),
                trans,
                theta: m.theta,
                betas,
            },
            ball,
            skin,
        }
    }

    /// Renders frame `index`.
    pub fn frame(&mut self, index: u64) -> Result<Frame, SynthError> {
        Ok(self.render_frame(index, |_| Ok(()))?.0)
    }

    /// Renders frame `index`, and the ideal depth that `rig`'s depth camera, beside the colour
    /// camera, measures of the same scene (its size and units; `rig.color` must be this
    /// generator's camera, [`Self::intrinsics`]).
    pub fn frame_with_depth_camera(
        &mut self,
        index: u64,
        rig: &sharpy_io::RigCalibration,
    ) -> Result<(Frame, Image<u16>), SynthError> {
        self.render_frame(index, |scene| render_depth_camera(scene, rig))
    }

    /// Renders frame `index`; `also` sees its posed scene before the colour camera renders it.
    fn render_frame<R>(
        &mut self,
        index: u64,
        also: impl FnOnce(&SceneView<'_>) -> Result<R, GeometryError>,
    ) -> Result<(Frame, R), SynthError> {
        let i = index as usize;
        let specs = if self.cfg.randomize {
            // An egocentric scene depends on where the hands are: it is made once they are posed.
            if self.cfg.view == View::ThirdPerson {
                let seed = scene_seed(self.cfg.seed, index);
                self.style = SceneStyle::with_photos(seed, None, &self.cfg.photos.0);
                self.background = render_background(&self.style, &self.intr)?;
            }
            self.randomized(i)
        } else {
            self.scripted(i)
        };
        let mut truths = Vec::new();
        let mut posed = Vec::new();
        for spec in &specs {
            let asset = self.assets.get(spec.side);
            let mano = asset
                .skinner
                .hand_to_mano(&spec.params)
                .map_err(SynthError::Pose)?;
            let mut out = asset.skinner.output();
            asset.skinner.forward(&mano, &mut out);
            let rot = rodrigues(spec.params.rot);
            let wrist = out.joints[0];
            let forearm = self
                .cfg
                .forearm
                .then(|| forearm_mesh(&rot, wrist, spec.params.betas[0]));
            posed.push(PosedHand {
                asset,
                vertices: out.vertices.iter().map(|v| v.map(|c| c as f32)).collect(),
                normals: out.normals.iter().map(|v| v.map(|c| c as f32)).collect(),
                skin: spec.skin,
                ball: spec.ball.map(|(c, r)| (c.map(|v| v as f32), r as f32)),
                forearm,
            });
            truths.push(HandTruth {
                side: spec.side,
                pose: Some(PoseAndShape {
                    pose_axis_angle: mano.pose,
                    pose_anatomical: spec.params.theta,
                    global_rot: spec.params.rot,
                    trans: spec.params.trans,
                    betas: spec.params.betas,
                }),
                keypoints: out.keypoints,
                segment_visible: None,
            });
        }
        let mut props = Vec::new();
        if self.cfg.randomize && self.cfg.view == View::Egocentric {
            (self.style, self.background) = table_scene(&self.cfg, &self.intr, index, &posed)?;
            props.extend(held_box(&mut Rng::stream(self.cfg.seed, PROP, index), &truths));
        }
        let extra = also(&SceneView {
            hands: &posed,
            props: &props,
            style: &self.style,
            color: &self.intr,
        })?;
        let light = Light {
            dir: self.style.light,
            ambient: self.style.ambient,
        };
        let layers = render_layers(
            &mut self.raster,
            &self.background,
            &posed,
            &props,
            light,
            &self.intr,
        )?;
        let Layers {
            depth,
            facing,
            mut color,
            hand_index,
            correspondence,
            visible,
        } = layers;
        for (t, v) in truths.iter_mut().zip(visible) {
            t.segment_visible = Some(v);
        }
        let seed = self.cfg.seed;
        let sensor = self.cfg.noise.then_some(&self.cfg.depth_noise);
        let depth = sensor_depth(
            &depth,
            &facing,
            sensor,
            &self.gauss,
            &mut Rng::stream(seed, DEPTH, index),
        );
        if self.cfg.noise {
            color_noise(&mut color, &self.gauss, &mut Rng::stream(seed, COLOR, index));
        }
        let frame = Frame {
            index,
            timestamp_ns: (index as f64 * 1e9 / self.cfg.fps.max(1e-6)).round() as u64,
            intrinsics: self.intr,
            color,
            depth,
            ground_truth: Some(GroundTruth {
                hands: truths,
                hand_index: Some(hand_index),
                correspondence: Some(correspondence),
            }),
        };
        Ok((frame, extra))
    }
}

/// The camera-frame wrist of a placed hand (its rest wrist joint moved by the translation; the
/// wrist is the root of the rotation, so the rotation leaves it where it is).
fn wrist_of(assets: &Assets, hand: &HandSpec) -> [f64; 3] {
    let j0 = assets.get(hand.side).skinner.rest_joints(&hand.params.betas)[0];
    [0, 1, 2].map(|a| j0[a] + hand.params.trans[a])
}

/// Seed of frame `index`'s randomized scene.
pub(crate) fn scene_seed(seed: u64, index: u64) -> u64 {
    seed ^ index.wrapping_mul(0x9E37_79B9)
}

/// β ~ N(0, 0.8²), clamped to ±2 (a plausible adult hand).
fn random_betas(rng: &mut Rng) -> [f64; NUM_BETAS] {
    std::array::from_fn(|_| (0.8 * rng.normal()).clamp(-2.0, 2.0))
}

/// Camera noise on colour: Gaussian, σ = 2 grey levels per channel.
fn color_noise(img: &mut Image<[u8; 3]>, gauss: &GaussTable, rng: &mut Rng) {
    let mut buf = [0.0f32; 4];
    let mut k = 4;
    for px in img.data_mut() {
        for c in px.iter_mut() {
            if k == 4 {
                buf = gauss.four(rng);
                k = 0;
            }
            // `as` saturates; +0.5 rounds (f32::round is a slow libm call).
            *c = (*c as f32 + 2.0 * buf[k] + 0.5) as u8;
            k += 1;
        }
    }
}
