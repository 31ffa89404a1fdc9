//! Per-frame rendering of the synthetic source: the posed hands, the held ball and the forearms
//! are rasterized together over the cached background, giving the ideal depth, the shaded colour
//! and the ground-truth images (hand index, correspondence image F, per-segment visibility).
//!
//! One rasterizer pass (visibility buffer) yields everything, so the ground truth is exactly what
//! the images show: F is c(v) interpolated with the visible triangle's barycentrics.

use crate::scene::{Background, Material, dot3, to_u8, unit3};
use sharpy_geometry::{GeometryError, Image, Intrinsics, Rasterizer, TriMesh};
use sharpy_hand::segments::NUM_LABELS;
use sharpy_hand::{CorrespondenceSpace, HandModel, Skinner};

/// What the renderer needs of one hand model, prepared once.
#[derive(Clone, Debug)]
pub struct HandAsset {
    /// The model (faces, side).
    pub model: HandModel,
    /// Its skinner.
    pub skinner: Skinner,
    /// c(v) per vertex.
    pub colors: Vec<[f32; 3]>,
    /// Segment label per vertex.
    pub labels: Vec<u8>,
    /// Vertices per label.
    pub label_counts: [u32; NUM_LABELS],
    /// Per-vertex albedo factor (freckles, creases: a little variation so the skin is not flat).
    pub tint: Vec<f32>,
}

/// Why a hand model cannot be used by the synthetic source.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    /// The skinner rejected the model.
    #[error("hand model ({side}): {message}")]
    Model {
        /// Which hand.
        side: &'static str,
        /// What was wrong.
        message: String,
    },
}

impl HandAsset {
    /// Prepares a model.
    pub fn new(model: HandModel) -> Result<Self, AssetError> {
        let side = model.side.name();
        let err = |e: String| AssetError::Model { side, message: e };
        let skinner = Skinner::new(&model).map_err(|e| err(e.to_string()))?;
        let space = CorrespondenceSpace::new(&model).map_err(|e| err(e.to_string()))?;
        let colors = space.colors().to_vec();
        let labels = space.vertex_labels().to_vec();
        let mut label_counts = [0u32; NUM_LABELS];
        for &l in &labels {
            if let Some(c) = label_counts.get_mut(l as usize) {
                *c += 1;
            }
        }
        let tint = model
            .v_template
            .iter()
            .map(|p| {
                let q = p.map(|v| v as f32 * 140.0);
                0.93 + 0.07 * crate::scene::fbm(q[0] + q[2] * 0.7, q[1] * 1.3 + q[2], 99)
            })
            .collect();
        Ok(HandAsset {
            model,
            skinner,
            colors,
            labels,
            label_counts,
            tint,
        })
    }
}

/// One posed hand ready to draw: camera-frame vertices and normals plus its props.
#[derive(Clone, Debug)]
pub struct PosedHand<'a> {
    /// The prepared model.
    pub asset: &'a HandAsset,
    /// Posed vertices (m, camera frame).
    pub vertices: Vec<[f32; 3]>,
    /// Vertex normals (unit, camera frame).
    pub normals: Vec<[f32; 3]>,
    /// Skin albedo (linear 0–1).
    pub skin: [f32; 3],
    /// Held ball: centre (m, camera frame) and radius (m).
    pub ball: Option<([f32; 3], f32)>,
    /// Forearm mesh (camera frame), drawn in the skin colour but not part of the hand.
    pub forearm: Option<TriMesh>,
}

/// The rendered layers of a frame (before the sensor model).
#[derive(Clone, Debug)]
pub struct Layers {
    /// Ideal depth (m).
    pub depth: Image<f32>,
    /// |cos| between normal and viewing ray.
    pub facing: Image<f32>,
    /// Shaded colour.
    pub color: Image<[u8; 3]>,
    /// 0 = no hand, k + 1 = hand k.
    pub hand_index: Image<u8>,
    /// c(v) of the visible hand surface (zero elsewhere).
    pub correspondence: Image<[f32; 3]>,
    /// Per hand: visible fraction of each segment's vertices.
    pub visible: Vec<[f32; NUM_LABELS]>,
}

#[derive(Clone, Copy)]
enum Owner {
    Hand(usize),
    Ball(usize),
    Forearm(usize),
    Prop(usize),
}

/// A held object other than the ball (rendered with its material, never part of a hand mask).
#[derive(Clone, Debug)]
pub struct Prop {
    /// Camera-frame mesh.
    pub mesh: TriMesh,
    /// Its look.
    pub material: Material,
}

/// Lighting of the foreground.
#[derive(Clone, Copy, Debug)]
pub struct Light {
    /// Towards the light, unit, camera frame.
    pub dir: [f32; 3],
    /// Ambient fraction.
    pub ambient: f32,
}

const BALL_COLOR: [f32; 3] = [0.85, 0.35, 0.1];

/// The mesh of a held ball of centre `c` and radius `r` (camera frame).
pub fn ball_mesh(c: [f32; 3], r: f32) -> TriMesh {
    TriMesh::uv_sphere(c, r, 16, 24)
}

/// Renders the hands and their props over the background.
pub fn render_layers(
    raster: &mut Rasterizer,
    bg: &Background,
    hands: &[PosedHand<'_>],
    props: &[Prop],
    light: Light,
    intr: &Intrinsics,
) -> Result<Layers, GeometryError> {
    // One combined mesh; `spans` maps triangle ranges to their owner.
    let mut verts: Vec<[f32; 3]> = Vec::new();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let mut spans: Vec<(usize, Owner, u32)> = Vec::new();
    let mut push = |v: &[[f32; 3]],
                    t: &[[u32; 3]],
                    owner: Owner,
                    verts: &mut Vec<[f32; 3]>,
                    tris: &mut Vec<[u32; 3]>| {
        let base = verts.len() as u32;
        verts.extend_from_slice(v);
        tris.extend(t.iter().map(|f| f.map(|i| i.saturating_add(base))));
        spans.push((tris.len(), owner, base));
    };
    for (k, h) in hands.iter().enumerate() {
        push(
            &h.vertices,
            &h.asset.model.faces,
            Owner::Hand(k),
            &mut verts,
            &mut tris,
        );
    }
    for (k, h) in hands.iter().enumerate() {
        if let Some((c, r)) = h.ball {
            let m = ball_mesh(c, r);
            push(&m.vertices, &m.triangles, Owner::Ball(k), &mut verts, &mut tris);
        }
        if let Some(m) = &h.forearm {
            push(
                &m.vertices,
                &m.triangles,
                Owner::Forearm(k),
                &mut verts,
                &mut tris,
            );
        }
    }
    for (k, p) in props.iter().enumerate() {
        push(
            &p.mesh.vertices,
            &p.mesh.triangles,
            Owner::Prop(k),
            &mut verts,
            &mut tris,
        );
    }
    let vis = raster.render(&verts, &tris, intr)?;
    let (w, h) = (intr.width, intr.height);
    let mut depth = bg.depth.clone();
    let mut facing = bg.facing.clone();
    let mut color = bg.color.clone();
    let mut hand_index = Image::new(w, h, 0u8);
    let mut correspondence = Image::new(w, h, [0.0f32; 3]);
    let owner_of = |tri: usize| spans.iter().find(|s| tri < s.0).map(|s| (s.1, s.2));
    for (x, y, s) in vis.covered() {
        let Some(&bgz) = depth.get(x, y) else { continue };
        if bgz > 0.0 && s.depth >= bgz {
            continue;
        }
        let Some((owner, base)) = owner_of(s.triangle as usize) else {
            continue;
        };
        let Some(tri) = tris.get(s.triangle as usize) else {
            continue;
        };
        let b = s.bary;
        let ray = unit3(intr.ray(x as f64, y as f64).map(|v| v as f32));
        let point = ray.map(|r| r * s.depth / ray[2].max(1e-6));
        let (albedo, normal, wrap) = match owner {
            Owner::Hand(k) => {
                let hand = &hands[k];
                let local = tri.map(|i| (i - base) as usize);
                let lerp3 = |a: &[[f32; 3]]| -> [f32; 3] {
                    let g = |j: usize| a.get(local[j]).copied().unwrap_or([0.0; 3]);
                    let (p, q, r) = (g(0), g(1), g(2));
                    std::array::from_fn(|c| p[c] * b[0] + q[c] * b[1] + r[c] * b[2])
                };
                let tint = local
                    .iter()
                    .zip(b)
                    .map(|(&i, bi)| hand.asset.tint.get(i).copied().unwrap_or(1.0) * bi)
                    .sum::<f32>();
                hand_index.set(x, y, (k + 1).min(255) as u8);
                correspondence.set(x, y, lerp3(&hand.asset.colors));
                (hand.skin.map(|c| c * tint), unit3(lerp3(&hand.normals)), 0.3)
            }
            Owner::Ball(k) => {
                let c = hands[k].ball.map_or([0.0; 3], |b| b.0);
                let n = unit3([point[0] - c[0], point[1] - c[1], point[2] - c[2]]);
                // Two seam bands, as on a tennis ball, so the surface is not uniform.
                let seam = (n[1] * 4.0).sin().abs() < 0.2 || n[0].abs() < 0.08;
                (BALL_COLOR.map(|v| if seam { v * 0.5 } else { v }), n, 0.0)
            }
            Owner::Forearm(k) => (
                hands[k].skin,
                face_normal(&tris, &verts, s.triangle as usize),
                0.3,
            ),
            Owner::Prop(k) => {
                let n = face_normal(&tris, &verts, s.triangle as usize);
                (props[k].material.albedo(point, n, k as u32), n, 0.0)
            }
        };
        // Two-sided: the lit side faces the camera.
        let normal = if dot3(normal, ray) > 0.0 {
            normal.map(|v| -v)
        } else {
            normal
        };
        let lambert = ((dot3(normal, light.dir) + wrap) / (1.0 + wrap)).max(0.0);
        let shade = light.ambient + (1.0 - light.ambient) * lambert;
        color.set(x, y, to_u8(albedo.map(|c| c * shade)));
        depth.set(x, y, s.depth);
        facing.set(x, y, dot3(normal, ray).abs());
    }
    let visible = hands
        .iter()
        .map(|hand| visible_fractions(hand, &depth, intr))
        .collect();
    Ok(Layers {
        depth,
        facing,
        color,
        hand_index,
        correspondence,
        visible,
    })
}

/// Per segment: the fraction of its vertices that are front-facing and not occluded (vertex
/// depth within 5 mm of the rendered depth at its pixel).
fn visible_fractions(hand: &PosedHand<'_>, depth: &Image<f32>, intr: &Intrinsics) -> [f32; NUM_LABELS] {
    let mut seen = [0u32; NUM_LABELS];
    for ((v, n), &label) in hand.vertices.iter().zip(&hand.normals).zip(&hand.asset.labels) {
        if dot3(*v, *n) >= 0.0 {
            continue;
        }
        let Some(uv) = intr.project(v.map(f64::from)) else {
            continue;
        };
        let Some((px, py)) = intr.pixel_of(uv) else {
            continue;
        };
        let Some(&z) = depth.get(px, py) else { continue };
        if (z - v[2]).abs() < 0.005
            && let Some(c) = seen.get_mut(label as usize)
        {
            *c += 1;
        }
    }
    std::array::from_fn(|l| {
        let n = hand.asset.label_counts[l];
        if n > 0 { seen[l] as f32 / n as f32 } else { 0.0 }
    })
}

fn face_normal(tris: &[[u32; 3]], verts: &[[f32; 3]], t: usize) -> [f32; 3] {
    let Some(tri) = tris.get(t) else {
        return [0.0, 0.0, -1.0];
    };
    let g = |i: u32| verts.get(i as usize).copied().unwrap_or([0.0; 3]);
    let (a, b, c) = (g(tri[0]), g(tri[1]), g(tri[2]));
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    unit3([
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ])
}

/// Skin albedo for a tone in [0, 1] (0 very light, 1 very dark), linear 0–1.
pub fn skin_albedo(tone: f64) -> [f32; 3] {
    const TONES: [[f32; 3]; 5] = [
        [0.96, 0.8, 0.7],
        [0.88, 0.67, 0.54],
        [0.74, 0.52, 0.38],
        [0.52, 0.35, 0.24],
        [0.33, 0.21, 0.14],
    ];
    let t = (tone.clamp(0.0, 1.0) * 4.0) as f32;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f32;
    std::array::from_fn(|c| TONES[i][c] * (1.0 - f) + TONES[i + 1][c] * f)
}
