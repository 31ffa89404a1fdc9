//! Checks of the built-in hand's surface and arrays: closed genus-0 manifold, outward winding,
//! size and proportions, joints, weights, tips, mirror symmetry, determinism.

use sharpy_hand::builtin::{builtin_hand, intended_joints};
use sharpy_hand::{HandModel, NUM_JOINTS, PARENTS, Side};
use std::collections::HashMap;

fn regress(m: &HandModel, verts: &[[f64; 3]]) -> Vec<[f64; 3]> {
    m.j_regressor
        .iter()
        .map(|row| {
            let mut j = [0.0; 3];
            for &(v, w) in row {
                for a in 0..3 {
                    j[a] += w * verts[v as usize][a];
                }
            }
            j
        })
        .collect()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn signed_volume(v: &[[f64; 3]], faces: &[[u32; 3]]) -> f64 {
    faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| v[i as usize]);
            (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]))
                / 6.0
        })
        .sum()
}

#[test]
fn closed_oriented_genus_zero_manifold() {
    for side in [Side::Right, Side::Left] {
        let m = builtin_hand(side);
        let nv = m.num_vertices();
        assert!((700..=3000).contains(&nv), "V = {nv}");
        let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
        for f in &m.faces {
            assert!(f.iter().all(|&i| (i as usize) < nv));
            assert!(f[0] != f[1] && f[1] != f[2] && f[0] != f[2], "degenerate {f:?}");
            for i in 0..3 {
                *directed.entry((f[i], f[(i + 1) % 3])).or_default() += 1;
            }
            // No zero-area triangles.
            let [a, b, c] = f.map(|i| m.v_template[i as usize]);
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let n = [
                u[1] * w[2] - u[2] * w[1],
                u[2] * w[0] - u[0] * w[2],
                u[0] * w[1] - u[1] * w[0],
            ];
            assert!(
                (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() > 1e-9,
                "sliver {f:?}"
            );
        }
        // Each directed edge once and its reverse once: manifold with consistent winding.
        for (&(a, b), &n) in &directed {
            assert_eq!(n, 1, "edge {a}->{b} used {n} times");
            assert_eq!(directed.get(&(b, a)), Some(&1), "edge {a}-{b} is a boundary");
        }
        let edges = directed.len() / 2;
        let euler = nv as i64 - edges as i64 + m.faces.len() as i64;
        assert_eq!(euler, 2, "Euler characteristic");
        let used: std::collections::HashSet<u32> = m.faces.iter().flatten().copied().collect();
        assert_eq!(used.len(), nv, "unused vertices");
        let vol = signed_volume(&m.v_template, &m.faces);
        // Outward normals; an adult hand is roughly 350–550 cm³.
        assert!(vol > 3.0e-4 && vol < 6.0e-4, "volume {vol}");
    }
}

#[test]
fn proportions_are_adult() {
    let m = builtin_hand(Side::Right);
    let j = regress(&m, &m.v_template);
    let middle_tip = m.v_template[m.tip_vertices[2] as usize];
    let length = dist(j[0], middle_tip);
    assert!((0.18..=0.19).contains(&length), "wrist → middle tip {length}");
    let width = palm_width(&m, &m.v_template);
    assert!((0.08..=0.09).contains(&width), "palm width {width}");
    let mut ylo = f64::MAX;
    let mut yhi = f64::MIN;
    for v in &m.v_template {
        if (-0.06..=-0.04).contains(&v[0]) && v[2].abs() < 0.02 {
            ylo = ylo.min(v[1]);
            yhi = yhi.max(v[1]);
        }
    }
    let thick = yhi - ylo;
    assert!((0.025..=0.032).contains(&thick), "palm thickness {thick}");
}

/// Palm breadth at the knuckles: z extent of the vertices near the MCP line that do not belong
/// to the thumb (weights of joints 13–15 small).
fn palm_width(m: &HandModel, verts: &[[f64; 3]]) -> f64 {
    let j = regress(m, verts);
    let knuckle_x = (j[1][0] + j[4][0] + j[7][0] + j[10][0]) / 4.0;
    let mut lo = f64::MAX;
    let mut hi = f64::MIN;
    for (v, w) in verts.iter().zip(&m.weights) {
        let thumb: f64 = w[13..16].iter().sum();
        if (v[0] - knuckle_x).abs() < 0.01 && thumb < 0.05 {
            lo = lo.min(v[2]);
            hi = hi.max(v[2]);
        }
    }
    hi - lo
}

#[test]
fn regressed_joints_match_intended_centres() {
    let m = builtin_hand(Side::Right);
    let j = regress(&m, &m.v_template);
    let intended = intended_joints(Side::Right);
    for k in 0..NUM_JOINTS {
        let e = dist(j[k], intended[k]);
        assert!(e < 1e-3, "joint {k} off by {e}");
        let sum: f64 = m.j_regressor[k].iter().map(|x| x.1).sum();
        assert!((sum - 1.0).abs() < 1e-9);
        assert!(m.j_regressor[k].iter().all(|x| x.1 > 0.0));
        assert!(m.j_regressor[k].len() >= 6, "joint {k} row too small");
    }
    assert_eq!(m.parents, PARENTS);
    // Joint order: index (1) on the thumb side of middle (4), pinky (7) outermost on the other.
    assert!(j[1][2] > j[4][2] && j[4][2] > j[10][2] && j[10][2] > j[7][2]);
    assert!(j[3][0] < j[1][0], "fingers point along −x");
    assert!(j[15][2] > j[1][2], "thumb on the +z side");
}

#[test]
fn weights_sum_to_one_and_are_smooth() {
    let m = builtin_hand(Side::Right);
    for w in &m.weights {
        let s: f64 = w.iter().sum();
        assert!((s - 1.0).abs() < 1e-12);
        assert!(w.iter().all(|&x| x >= 0.0));
    }
    // Smooth: along every edge the change is bounded by the steepest blend (smoothstep over
    // ≥ 1 cm has slope ≤ 150 per metre; the folds of the finger webs bring vertices of two
    // fingers close, hence the margin), and no edge jumps by more than 0.75.
    let mut worst = 0.0f64;
    for f in &m.faces {
        for i in 0..3 {
            let (a, b) = (f[i] as usize, f[(i + 1) % 3] as usize);
            let len = dist(m.v_template[a], m.v_template[b]);
            for k in 0..NUM_JOINTS {
                let jump = (m.weights[a][k] - m.weights[b][k]).abs();
                assert!(jump <= 150.0 * len + 0.3, "weight {k} jumps {jump} over {len} m");
                worst = worst.max(jump);
            }
        }
    }
    assert!(worst < 0.75, "weight jump {worst}");
    // Every joint drives some vertices.
    for k in 0..NUM_JOINTS {
        let dominant = m
            .weights
            .iter()
            .filter(|w| w.iter().enumerate().all(|(i, &x)| i == k || x <= w[k]))
            .count();
        assert!(dominant >= 20, "joint {k} dominates only {dominant} vertices");
    }
}

#[test]
fn tips_are_extreme_along_their_fingers() {
    let m = builtin_hand(Side::Right);
    let j = regress(&m, &m.v_template);
    // (tip slot, distal joint) in the order thumb, index, middle, ring, pinky.
    for (slot, dj) in [(0, 15), (1, 3), (2, 6), (3, 12), (4, 9)] {
        let tip = m.v_template[m.tip_vertices[slot] as usize];
        let parent = j[PARENTS[dj] as usize];
        let axis = {
            let d = [tip[0] - parent[0], tip[1] - parent[1], tip[2] - parent[2]];
            let n = dist(tip, parent);
            d.map(|x| x / n)
        };
        let proj = |p: [f64; 3]| (0..3).map(|a| (p[a] - j[dj][a]) * axis[a]).sum::<f64>();
        for (v, w) in m.v_template.iter().zip(&m.weights) {
            if w[dj] > 0.5 {
                assert!(proj(*v) <= proj(tip) + 1e-9, "tip {slot} is not extreme");
            }
        }
        assert!(m.weights[m.tip_vertices[slot] as usize][dj] > 0.99);
    }
}

#[test]
fn left_is_mirror_of_right() {
    let r = builtin_hand(Side::Right);
    let l = builtin_hand(Side::Left);
    assert_eq!(l.side, Side::Left);
    for (a, b) in r.v_template.iter().zip(&l.v_template) {
        assert_eq!([a[0], a[1], -a[2]], *b);
    }
    for (a, b) in r.faces.iter().zip(&l.faces) {
        assert_eq!([a[0], a[2], a[1]], *b);
    }
    assert_eq!(r.weights, l.weights);
    assert_eq!(r.j_regressor, l.j_regressor);
    assert_eq!(r.tip_vertices, l.tip_vertices);
}

#[test]
fn deterministic_and_fast() {
    let t = std::time::Instant::now();
    let a = builtin_hand(Side::Right);
    let elapsed = t.elapsed();
    let b = builtin_hand(Side::Right);
    assert_eq!(a, b);
    assert!(elapsed.as_millis() < 100, "took {elapsed:?}");
}

fn shaped(m: &HandModel, k: usize, beta: f64) -> Vec<[f64; 3]> {
    m.v_template
        .iter()
        .enumerate()
        .map(|(v, p)| [0, 1, 2].map(|a| p[a] + beta * m.shapedirs[(v * 3 + a) * 10 + k]))
        .collect()
}

#[test]
fn shape_directions_do_what_they_say() {
    let m = builtin_hand(Side::Right);
    let measure = |verts: &[[f64; 3]]| {
        let j = regress(&m, verts);
        let tip = |s: usize| verts[m.tip_vertices[s] as usize];
        let finger = dist(j[4], tip(2));
        let thumb = dist(j[13], tip(0));
        let pinky = dist(j[7], tip(4));
        let index_ring = dist(j[1], tip(1)) / dist(j[10], tip(3));
        let palm_len = dist(j[0], j[4]);
        let radius = {
            // Half-width of the middle finger at its PIP joint.
            let pip = j[5];
            verts
                .iter()
                .zip(&m.weights)
                .filter(|(v, w)| (v[0] - pip[0]).abs() < 0.003 && w[4] + w[5] + w[6] > 0.9)
                .map(|(v, _)| (v[2] - pip[2]).abs())
                .fold(0.0, f64::max)
        };
        let spread = {
            let a = [tip(1)[0] - j[1][0], tip(1)[2] - j[1][2]];
            let b = [tip(4)[0] - j[7][0], tip(4)[2] - j[7][2]];
            (a[1].atan2(-a[0]) - b[1].atan2(-b[0])).abs()
        };
        let mut ylo = f64::MAX;
        let mut yhi = f64::MIN;
        for v in verts {
            if (v[0] + 0.05).abs() < 0.01 && (v[2] - 0.0).abs() < 0.02 {
                ylo = ylo.min(v[1]);
                yhi = yhi.max(v[1]);
            }
        }
        [
            dist(j[0], tip(2)),
            palm_width(&m, verts),
            palm_len,
            finger,
            radius,
            thumb,
            index_ring,
            pinky,
            yhi - ylo,
            spread,
        ]
    };
    let base = measure(&m.v_template);
    for k in 0..10 {
        let plus = measure(&shaped(&m, k, 1.0));
        let minus = measure(&shaped(&m, k, -1.0));
        let rel = |i: usize| (plus[i] - minus[i]) / (2.0 * base[i]);
        // The claimed measurement moves by roughly the documented step per unit β …
        let own = rel(k);
        assert!(own > 0.015, "β{k} changes its own measure by only {own}");
        // … and β3 (finger length) leaves the palm width nearly alone.
        if k == 3 {
            assert!(rel(1).abs() < 0.005, "β3 changes palm width by {}", rel(1));
        }
        // ±2 still gives a closed, outward hand of plausible size.
        for beta in [-2.0, 2.0] {
            let v = shaped(&m, k, beta);
            let vol = signed_volume(&v, &m.faces);
            assert!(vol > 2.0e-4 && vol < 8.0e-4, "β{k} = {beta}: volume {vol}");
        }
    }
}

#[test]
fn obj_and_ply_export() {
    use sharpy_hand::export::{write_obj, write_ply};
    let m = builtin_hand(Side::Right);
    let dir = std::env::temp_dir();
    let obj = dir.join("sharpy_builtin_test.obj");
    write_obj(&obj, &m.v_template, &m.faces).unwrap();
    let text = std::fs::read_to_string(&obj).unwrap();
    assert_eq!(
        text.lines().filter(|l| l.starts_with("v ")).count(),
        m.num_vertices()
    );
    assert_eq!(
        text.lines().filter(|l| l.starts_with("f ")).count(),
        m.faces.len()
    );
    let ply = dir.join("sharpy_builtin_test.ply");
    let colors = vec![[255u8, 128, 0]; m.num_vertices()];
    write_ply(&ply, &m.v_template, &m.faces, Some(&colors)).unwrap();
    let text = std::fs::read_to_string(&ply).unwrap();
    assert!(text.contains(&format!("element vertex {}", m.num_vertices())));
    assert!(text.contains("property uchar red"));
    assert!(text.lines().any(|l| l.ends_with(" 255 128 0")));
    let err = write_ply("/nonexistent/dir/x.ply", &m.v_template, &m.faces, None).unwrap_err();
    assert!(err.to_string().contains("/nonexistent/dir/x.ply"));
    assert!(write_ply(&ply, &m.v_template, &m.faces, Some(&colors[..3])).is_err());
    let _ = std::fs::remove_file(obj);
    let _ = std::fs::remove_file(ply);
}
