//! Synthetic correspondences made directly from the built-in hand: pose it with a known Ω, render
//! it at 640×480, and take the covered pixels as C3d (the visible vertex of each pixel with noise
//! on its position, its true normal) and C2d (the rendered correspondence colour), plus the mask.
#![allow(dead_code)]

use sharpy_geometry::{Image, Intrinsics, RasterOptions, Rasterizer};
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::{HandParams, Side};
use sharpy_messages::{BBox, Match2d, Match3d};
use sharpy_tracking::energy::{FrameData, HandContext};

/// The tests' seeded generator.
pub use sharpy_rng::SplitMix64 as Rng;

/// One synthetic observation of the hand.
pub struct Scene {
    pub ctx: HandContext,
    pub truth: HandParams,
    pub keypoints: [[f64; 3]; 21],
    pub intr: Intrinsics,
    pub c3d: Vec<Match3d>,
    pub c2d: Vec<Match2d>,
    pub mask: Image<u8>,
    pub bbox: BBox,
    pub active: Vec<bool>,
}

impl Scene {
    pub fn data(&self) -> FrameData<'_> {
        FrameData {
            c3d: &self.c3d,
            active: &self.active,
            c2d: &self.c2d,
            intrinsics: Some(&self.intr),
            mask: Some((&self.mask, self.bbox)),
            landmarks: None,
        }
    }
}

/// A moderately bent right hand, palm towards the camera, 45 cm away.
pub fn bent_pose() -> HandParams {
    let mut p = HandParams {
        rot: [1.45, 0.25, -0.2],
        trans: [0.02, -0.01, 0.45],
        ..HandParams::default()
    };
    // Fingers: MCP bend, splay, PIP, DIP.
    for f in 0..4 {
        p.theta[4 * f] = 0.35 + 0.05 * f as f64;
        p.theta[4 * f + 1] = 0.05 * (f as f64 - 1.5);
        p.theta[4 * f + 2] = 0.5;
        p.theta[4 * f + 3] = 0.2;
    }
    p.theta[16] = 0.3;
    p.theta[19] = 0.25;
    p.theta[22] = 0.2;
    p.betas = [0.6, -0.4, 0.3, 0.0, 0.2, -0.2, 0.1, 0.0, 0.0, 0.1];
    p
}

/// Renders `truth` and builds the correspondences: every `step`-th covered pixel gives a C3d pair
/// (the pixel's nearest triangle corner, its posed position + N(0, noise²) per axis, its normal)
/// and every covered pixel a C2d pixel (when `c2d_step` divides its index).
pub fn scene(truth: HandParams, noise: f64, step: usize, c2d_step: usize, seed: u64) -> Scene {
    let model = builtin_hand(Side::Right);
    let ctx = HandContext::new(&model).expect("model");
    let intr = Intrinsics::default_vga();
    let mut skin = ctx.skinner.output();
    ctx.skinner.forward_hand(&truth, &mut skin).expect("pose");
    let v32: Vec<[f32; 3]> = skin.vertices.iter().map(|v| v.map(|x| x as f32)).collect();
    let mut raster = Rasterizer::new(RasterOptions::default());
    let vis = raster.render(&v32, &ctx.faces, &intr).expect("render");
    let rect = vis.covered_rect().expect("hand visible");
    let bbox = BBox {
        x0: rect.x0,
        y0: rect.y0,
        x1: rect.x1 + 1,
        y1: rect.y1 + 1,
    };
    let mut mask = Image::new(bbox.width(), bbox.height(), 0u8);
    let mut rng = Rng(seed);
    let (mut c3d, mut c2d) = (Vec::new(), Vec::new());
    for (k, (x, y, s)) in vis.covered().enumerate() {
        mask.set(x - bbox.x0, y - bbox.y0, 255);
        let tri = ctx.faces[s.triangle as usize];
        let b = s.bary;
        let corner = (0..3).max_by(|&i, &j| b[i].total_cmp(&b[j])).unwrap_or(0);
        let v = tri[corner];
        let c: [f32; 3] = std::array::from_fn(|ch| {
            (0..3)
                .map(|i| b[i] as f64 * ctx.colors[tri[i] as usize][ch])
                .sum::<f64>() as f32
        });
        if k % c2d_step == 0 {
            c2d.push(Match2d {
                pixel: [x, y],
                target: c,
                label: ctx.labels[v as usize],
            });
        }
        if k % step == 0 {
            let p = skin.vertices[v as usize];
            let n = skin.normals[v as usize];
            c3d.push(Match3d {
                pixel: [x, y],
                point: std::array::from_fn(|a| (p[a] + noise * rng.normal()) as f32),
                normal: n.map(|x| x as f32),
                vertex: v,
                label: ctx.labels[v as usize],
                distance: 0.0,
            });
        }
    }
    let active = vec![true; c3d.len()];
    Scene {
        ctx,
        truth,
        keypoints: skin.keypoints,
        intr,
        c3d,
        c2d,
        mask,
        bbox,
        active,
    }
}

/// Ω moved away from `p` by a fixed perturbation of every group (scaled by `s`).
pub fn perturbed(p: &HandParams, s: f64) -> HandParams {
    let mut q = *p;
    for (i, r) in q.rot.iter_mut().enumerate() {
        *r += s * [0.08, -0.06, 0.05][i];
    }
    for (i, t) in q.trans.iter_mut().enumerate() {
        *t += s * [0.01, -0.008, 0.012][i];
    }
    for (i, t) in q.theta.iter_mut().enumerate() {
        *t += s * 0.12 * if i % 3 == 0 { 1.0 } else { -0.7 };
    }
    for (i, b) in q.betas.iter_mut().enumerate() {
        *b -= s * 0.3 * ((i % 3) as f64 - 1.0);
    }
    q
}

/// Mean keypoint error (m) of Ω against the scene's truth.
pub fn keypoint_error(ctx: &HandContext, p: &HandParams, truth: &[[f64; 3]; 21]) -> f64 {
    let mut skin = ctx.skinner.output();
    ctx.skinner.forward_hand(p, &mut skin).expect("pose");
    skin.keypoints
        .iter()
        .zip(truth)
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt())
        .sum::<f64>()
        / 21.0
}
