//! A rendered test frame of the built-in hand with exact ground truth (mask, F, labels, surface
//! points), shared by the matching/labels tests here and the node tests of `sharpy-nodes`.
#![allow(dead_code)]

use sharpy_geometry::{Image, Intrinsics, NO_TRIANGLE, RasterOptions, Rasterizer};
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::{CorrespondenceSpace, HandModel, HandParams, Side, Skinner};
use sharpy_messages::{Frame, GroundTruth, HandTruth, PoseAndShape};

/// A frame and what is exactly true about it.
pub struct Scene {
    /// The frame (depth in mm, ground truth with hand index and F).
    pub frame: Frame,
    /// The model rendered.
    pub model: HandModel,
    /// Its correspondence space.
    pub space: CorrespondenceSpace,
    /// Posed vertices (m, camera frame).
    pub vertices: Vec<[f32; 3]>,
    /// Per pixel: label d(c(v)) of the visible triangle's dominant vertex, 255 off the hand.
    pub true_labels: Image<u8>,
    /// Per pixel: the labels of the visible triangle's three vertices (a pixel on a triangle that
    /// spans a segment boundary truly lies on that boundary), 255 off the hand.
    pub tri_labels: Image<[u8; 3]>,
    /// Per pixel: rendered depth in metres (exact, before mm rounding), 0 off the hand.
    pub true_depth: Image<f32>,
}

/// The hand parameters used: palm to the camera, 0.5 m away, fingers slightly bent.
pub fn params(side: Side) -> HandParams {
    let mut p = HandParams {
        rot: [std::f64::consts::FRAC_PI_2, 0.0, 0.0],
        trans: [if side == Side::Right { 0.08 } else { -0.08 }, 0.0, 0.5],
        ..Default::default()
    };
    for (i, t) in p.theta.iter_mut().enumerate() {
        *t = match i % 4 {
            0 => 0.2,
            2 => 0.3,
            _ => 0.0,
        };
    }
    p.betas[0] = 0.5;
    p
}

/// Renders one hand at 640×480.
pub fn scene(side: Side) -> Scene {
    scene_with(side, params(side))
}

/// Renders one hand with the given parameters at 640×480.
pub fn scene_with(side: Side, p: HandParams) -> Scene {
    let model = builtin_hand(side);
    let space = CorrespondenceSpace::new(&model).expect("correspondence space");
    let skinner = Skinner::new(&model).expect("skinner");
    let mut out = skinner.output();
    skinner.forward_hand(&p, &mut out).expect("forward");
    let vertices: Vec<[f32; 3]> = out.vertices.iter().map(|v| v.map(|x| x as f32)).collect();
    let intr = Intrinsics::default_vga();
    let mut r = Rasterizer::new(RasterOptions::default());
    let vis = r.render(&vertices, &model.faces, &intr).expect("render");
    let depth = vis.depth_mm();
    let hand_index = vis.mask().map(|&m| u8::from(m != 0));
    let mut corr = Image::new(intr.width, intr.height, [0.0f32; 3]);
    vis.interpolate_with(space.colors(), &mut corr, |v, b| {
        [0, 1, 2].map(|c| v[0][c] * b[0] + v[1][c] * b[1] + v[2][c] * b[2])
    })
    .expect("interpolate");
    let labels = space.vertex_labels();
    let true_labels = Image::from_fn(intr.width, intr.height, |x, y| match vis.sample(x, y) {
        Some(s) if s.triangle != NO_TRIANGLE => {
            let tri = model.faces[s.triangle as usize];
            let k = (0..3)
                .max_by(|&a, &b| s.bary[a].total_cmp(&s.bary[b]))
                .unwrap_or(0);
            labels[tri[k] as usize]
        }
        _ => 255,
    });
    let tri_labels = Image::from_fn(intr.width, intr.height, |x, y| match vis.sample(x, y) {
        Some(s) if s.triangle != NO_TRIANGLE => model.faces[s.triangle as usize].map(|v| labels[v as usize]),
        _ => [255; 3],
    });
    let true_depth = vis.depth().clone();
    let mano = skinner.hand_to_mano(&p).expect("mano");
    let truth = HandTruth {
        side,
        pose: Some(PoseAndShape {
            pose_axis_angle: mano.pose,
            pose_anatomical: p.theta,
            global_rot: p.rot,
            trans: p.trans,
            betas: p.betas,
        }),
        keypoints: out.keypoints,
        segment_visible: None,
    };
    let frame = Frame {
        index: 0,
        timestamp_ns: 0,
        intrinsics: intr,
        color: Image::new(intr.width, intr.height, [0u8; 3]),
        depth,
        ground_truth: Some(GroundTruth {
            hands: vec![truth],
            hand_index: Some(hand_index),
            correspondence: Some(corr),
        }),
    };
    Scene {
        frame,
        model,
        space,
        vertices,
        true_labels,
        tri_labels,
        true_depth,
    }
}

/// The ground-truth detection of a scene: box from the hand index, mask and F cropped.
pub fn truth_detection(s: &Scene) -> sharpy_messages::DetectedHand {
    let gt = s.frame.ground_truth.as_ref().expect("truth");
    let idx = gt.hand_index.as_ref().expect("index");
    let corr = gt.correspondence.as_ref().expect("F");
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (x, y, &k) in idx.pixels() {
        if k == 1 {
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x + 1);
            y1 = y1.max(y + 1);
        }
    }
    let bbox = sharpy_messages::BBox { x0, y0, x1, y1 };
    let (w, h) = (bbox.width(), bbox.height());
    sharpy_messages::DetectedHand {
        side: gt.hands[0].side,
        score: 1.0,
        bbox,
        mask: Image::from_fn(w, h, |x, y| {
            if idx.get(x + x0, y + y0) == Some(&1) {
                255
            } else {
                0
            }
        }),
        correspondence: Image::from_fn(w, h, |x, y| corr.get(x + x0, y + y0).copied().unwrap_or([0.0; 3])),
        detector: None,
        landmarks: None,
    }
}
