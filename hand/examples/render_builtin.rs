//! Renders the built-in hand in a few views and poses to PNG files, so that a person can look at
//! it: per side a montage of the rest pose in four views, a half curl and a fist.
//!   cargo run --release -p sharpy-hand --example render_builtin [OUT_DIR]   (default out/builtin_render)
#![allow(clippy::needless_range_loop)]

use sharpy_core::vec3::{cross, dot, normalize_or_zero};
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::{ManoParams, Side, Skinner};

type V3 = [f64; 3];

/// Orthographic z-buffer render looking along `-view_dir` (camera at +view_dir), `up` on screen.
fn render(verts: &[V3], faces: &[[u32; 3]], view: V3, up: V3, size: usize) -> Vec<u8> {
    let n = normalize_or_zero(view);
    let right = cross(up, n);
    let proj: Vec<[f64; 3]> = verts
        .iter()
        .map(|&p| [dot(p, right), dot(p, up), dot(p, n)])
        .collect();
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in &proj {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]) * 1.1;
    let cx = 0.5 * (lo[0] + hi[0]);
    let cy = 0.5 * (lo[1] + hi[1]);
    let to_px = |p: [f64; 3]| {
        [
            ((p[0] - cx) / span + 0.5) * size as f64,
            (0.5 - (p[1] - cy) / span) * size as f64,
            p[2],
        ]
    };
    let mut zbuf = vec![f64::MIN; size * size];
    let mut img = vec![30u8; size * size];
    let light = [0.3, 0.5, 1.0];
    let ll = dot(light, light).sqrt();
    for f in faces {
        let [a, b, c] = f.map(|i| to_px(proj[i as usize]));
        let wn = cross(
            [0, 1, 2].map(|k| verts[f[1] as usize][k] - verts[f[0] as usize][k]),
            [0, 1, 2].map(|k| verts[f[2] as usize][k] - verts[f[0] as usize][k]),
        );
        let pn = [dot(wn, right), dot(wn, up), dot(wn, n)];
        let len = dot(pn, pn).sqrt().max(1e-30);
        // Back faces are drawn dark red-ish grey so that inside-out patches stand out.
        let shade = dot(pn, light) / (len * ll);
        let value = if pn[2] >= 0.0 {
            (60.0 + 195.0 * shade.max(0.0)) as u8
        } else {
            10
        };
        let minx = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
        let maxx = (a[0].max(b[0]).max(c[0]).ceil() as usize).min(size - 1);
        let miny = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
        let maxy = (a[1].max(b[1]).max(c[1]).ceil() as usize).min(size - 1);
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if area.abs() < 1e-12 {
            continue;
        }
        for y in miny..=maxy {
            for x in minx..=maxx {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let w0 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) / area;
                let w1 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * a[2] + w1 * b[2] + w2 * c[2];
                if z > zbuf[y * size + x] {
                    zbuf[y * size + x] = z;
                    img[y * size + x] = value;
                }
            }
        }
    }
    img
}

fn fist_pose(amount: f64) -> [V3; 16] {
    let mut p = [[0.0; 3]; 16];
    for chain in [[1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12]] {
        p[chain[0]] = [0.0, 0.0, 1.2 * amount];
        p[chain[1]] = [0.0, 0.0, 1.6 * amount];
        p[chain[2]] = [0.0, 0.0, 0.9 * amount];
    }
    // Thumb flexion of the right hand: the tip moves toward the palm (−y) and the fingers (−z).
    let axis = [0.77, -0.45, 0.45];
    for (j, a) in [(13, 0.5), (14, 0.6), (15, 0.8)] {
        p[j] = axis.map(|x| x * a * amount);
    }
    p
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "out/builtin_render".into()),
    );
    std::fs::create_dir_all(&dir)?;
    for side in [Side::Right, Side::Left] {
        let m = builtin_hand(side);
        let views: [(&str, V3, V3); 4] = [
            ("palm", [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0]),
            ("back", [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]),
            ("radial", [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]),
            ("oblique", [0.5, -0.6, 0.6], [-1.0, 0.0, 0.0]),
        ];
        let mut tiles = Vec::new();
        for (_, view, up) in views {
            tiles.push(render(&m.v_template, &m.faces, view, up, 300));
        }
        for (name, amount) in [("half", 0.5), ("fist", 1.0)] {
            let mut aa = fist_pose(amount);
            if side == Side::Left {
                // A mirrored rotation has axis-angle −M·ω, M = diag(1, 1, −1).
                aa = aa.map(|w| [-w[0], -w[1], w[2]]);
            }
            let skinner = Skinner::new(&m)?;
            let mut out = skinner.output();
            let mut params = ManoParams::default();
            for (k, w) in aa.iter().enumerate() {
                params.pose[3 * k..3 * k + 3].copy_from_slice(w);
            }
            skinner.forward(&params, &mut out);
            let posed = out.vertices;
            for view in [[0.0, 0.0, 1.0], [0.4, -0.6, 0.7]] {
                let _ = name;
                tiles.push(render(&posed, &m.faces, view, [-1.0, 0.0, 0.0], 300));
            }
        }
        // 4 × 2 montage: rest palm, back, radial, oblique; half radial, oblique; fist radial, oblique.
        let (tw, cols) = (300, 4);
        let rows = tiles.len().div_ceil(cols);
        let mut img = vec![0u8; tw * cols * tw * rows];
        for (i, t) in tiles.iter().enumerate() {
            let (ox, oy) = ((i % cols) * tw, (i / cols) * tw);
            for y in 0..tw {
                for x in 0..tw {
                    img[(oy + y) * tw * cols + ox + x] = t[y * tw + x];
                }
            }
        }
        let path = dir.join(format!("{}.png", side.name()));
        image::GrayImage::from_raw((tw * cols) as u32, (tw * rows) as u32, img)
            .ok_or("montage size")?
            .save(&path)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
