//! Registration against the truth: a scene (a wall, a ball in front of it) rendered by a depth
//! camera of other intrinsics and resolution, 2.5 cm to the side of the colour camera and turned
//! 1°, registered onto the colour grid and compared with the colour camera's own render of it.

use sharpy_geometry::{Extrinsic, Image, Intrinsics, RasterOptions, Rasterizer, Registration, TriMesh};

/// Depth error (mm) that means another surface, not noise.
const OTHER_SURFACE_MM: i32 = 20;

fn scene() -> TriMesh {
    let mut s = TriMesh::quad([
        [-1.5, -1.0, 1.2],
        [1.5, -1.0, 1.2],
        [1.5, 1.0, 1.2],
        [-1.5, 1.0, 1.2],
    ]);
    s.append(&TriMesh::uv_sphere([0.05, 0.02, 0.6], 0.12, 48, 64));
    // A slanted board: a surface whose depth changes across it.
    s.append(&TriMesh::quad([
        [-0.45, 0.1, 0.8],
        [-0.15, 0.1, 0.9],
        [-0.15, 0.35, 0.9],
        [-0.45, 0.35, 0.8],
    ]));
    s
}

/// Turned by `deg` about y, then moved by `t`: the depth → colour transform.
fn extrinsic(deg: f64, t: [f64; 3]) -> Extrinsic {
    let (s, c) = deg.to_radians().sin_cos();
    Extrinsic::new([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], t).expect("a rotation")
}

/// Whether any 3×3 neighbour of (x, y) in `truth` is empty or on another surface.
fn near_an_edge(truth: &Image<u16>, x: u32, y: u32) -> bool {
    let here = i32::from(*truth.get(x, y).unwrap_or(&0));
    for dy in -1i32..=1 {
        for dx in -1i32..=1 {
            let (nx, ny) = (x as i32 + dx, y as i32 + dy);
            if nx < 0 || ny < 0 {
                return true;
            }
            match truth.get(nx as u32, ny as u32) {
                Some(&d) if d > 0 && (i32::from(d) - here).abs() <= OTHER_SURFACE_MM => {}
                _ => return true,
            }
        }
    }
    false
}

#[test]
fn registered_depth_matches_the_colour_cameras_own_depth() {
    let color = Intrinsics::new(915.0, 912.0, 641.3, 358.7, 1280, 720).expect("colour");
    let depth_k = Intrinsics::new(505.0, 507.0, 321.2, 243.9, 640, 480).expect("depth");
    // The depth camera sits 2.5 cm to the colour camera's left: p_c = R·p_d + t.
    let to_color = extrinsic(1.0, [0.025, 0.0, 0.0]);
    let mesh = scene();
    // The scene in the depth camera's frame: p_d = Rᵀ·(p_c − t).
    let to_depth = |p: [f64; 3]| -> [f64; 3] {
        let (s, c) = 1f64.to_radians().sin_cos();
        let r_t = [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]];
        let q = [p[0] - 0.025, p[1], p[2]];
        std::array::from_fn(|i| r_t[i][0] * q[0] + r_t[i][1] * q[1] + r_t[i][2] * q[2])
    };
    let in_depth_frame: Vec<[f32; 3]> = mesh
        .vertices
        .iter()
        .map(|p| to_depth(p.map(f64::from)).map(|c| c as f32))
        .collect();
    let mut raster = Rasterizer::new(RasterOptions::default());
    let mut depth = raster
        .render(&in_depth_frame, &mesh.triangles, &depth_k)
        .expect("depth render")
        .depth_mm();
    // A hole in the measurement, on the wall: it must stay one.
    for y in 60..120 {
        for x in 480..560 {
            depth.set(x, y, 0);
        }
    }
    let truth = raster
        .render(&mesh.vertices, &mesh.triangles, &color)
        .expect("colour render")
        .depth_mm();

    let reg = Registration::new(depth_k, color, to_color).expect("registration");
    let mut out = Image::new(1, 1, 0u16);
    let stats = reg.register(&depth, &mut out).expect("register");
    assert_eq!(out.size(), (1280, 720));

    let (mut errors, mut across, mut surface, mut covered) = (Vec::new(), 0usize, 0usize, 0usize);
    for y in 0..720 {
        for x in 0..1280 {
            let (t, r) = (
                i32::from(*truth.get(x, y).unwrap()),
                i32::from(*out.get(x, y).unwrap()),
            );
            if t == 0 {
                continue;
            }
            let edge = near_an_edge(&truth, x, y);
            if r > 0 && (r - t).abs() > OTHER_SURFACE_MM && !edge {
                across += 1;
            }
            if edge {
                continue;
            }
            if r > 0 {
                errors.push((r - t).abs());
            }
            // Coverage counts the surface both cameras see: the depth camera measured it.
            let p = color.unproject(x as f64, y as f64, f64::from(t) * 1e-3);
            let q = to_depth(p);
            let seen = depth_k
                .project(q)
                .and_then(|uv| depth_k.pixel_of(uv))
                .and_then(|(u, v)| depth.get(u, v))
                .is_some_and(|&d| d > 0 && (f64::from(d) - 1e3 * q[2]).abs() <= f64::from(OTHER_SURFACE_MM));
            if seen {
                surface += 1;
                covered += usize::from(r > 0);
            }
        }
    }
    errors.sort_unstable();
    let median = errors[errors.len() / 2];
    let covered_share = covered as f64 / surface as f64;
    eprintln!(
        "{stats:?}: median error {median} mm over {} pixels, {across} across an edge, {:.2} % of the surface covered",
        errors.len(),
        100.0 * covered_share
    );
    assert!(median <= 1, "median error {median} mm on surfaces");
    assert_eq!(across, 0, "pixels given the depth of another surface");
    // Where the depth camera measured the surface, the registered image covers it: no gaps from
    // the resolution difference.
    assert!(
        covered_share > 0.995,
        "{:.2} % of the surface covered",
        100.0 * covered_share
    );

    // The hole: the wall points behind the depth pixels that measured nothing stay empty.
    let mut in_hole = 0;
    let mut hole = 0;
    for y in 60..120u32 {
        for x in 480..560u32 {
            if !(62..118).contains(&y) || !(482..558).contains(&x) {
                continue;
            }
            // The wall point seen by depth pixel (x, y), in the colour image.
            let z = 1.2f64 / 1.0;
            let p = depth_k.unproject(x as f64, y as f64, z);
            let q = to_color.apply(p);
            // Depth pixel's ray hits the wall (z = 1.2 in the colour frame) close to q.
            if let Some(px) = color.pixel_of(color.project(q).expect("in front")) {
                hole += 1;
                if *out.get(px.0, px.1).unwrap() > 0 {
                    in_hole += 1;
                }
            }
        }
    }
    assert!(hole > 1000, "{hole}");
    assert_eq!(
        in_hole, 0,
        "{in_hole} of {hole} pixels behind the hole got a depth"
    );
}
