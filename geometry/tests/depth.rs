//! Back-projection of depth images and per-pixel normals.

use sharpy_geometry::{Image, Intrinsics, backproject, backproject_points, normals_from_points};

#[test]
fn backprojects_mm_and_metres_consistently() {
    let k = Intrinsics::new(500.0, 510.0, 31.5, 23.5, 64, 48).unwrap();
    let mm = Image::from_fn(
        64,
        48,
        |u, v| if (u + v) % 7 == 0 { 0 } else { 400 + (u + v) as u16 },
    );
    let m = mm.map(|&d| d as f32 / 1000.0);
    let (pm, pf) = (backproject(&mm, &k).unwrap(), backproject(&m, &k).unwrap());
    for (u, v, p) in pm.pixels() {
        let q = pf.get(u, v).unwrap();
        let d = *mm.get(u, v).unwrap();
        if d == 0 {
            assert!(p.iter().chain(q).all(|x| x.is_nan()));
            continue;
        }
        let z = d as f64 / 1000.0;
        let expect = k.unproject(u as f64, v as f64, z);
        for c in 0..3 {
            assert!((p[c] as f64 - expect[c]).abs() < 1e-6 && (q[c] as f64 - expect[c]).abs() < 1e-6);
        }
        // The point projects back onto its pixel centre.
        let uv = k.project(p.map(f64::from)).unwrap();
        assert!((uv[0] - u as f64).abs() < 1e-3 && (uv[1] - v as f64).abs() < 1e-3);
    }
    let list = backproject_points(&mm, &k).unwrap();
    assert_eq!(list.len(), mm.data().iter().filter(|&&d| d != 0).count());
    for pp in &list {
        assert_eq!(pm.get(pp.u, pp.v), Some(&pp.point));
    }
}

#[test]
fn metres_missing_values() {
    let k = Intrinsics::new(100.0, 100.0, 1.0, 0.0, 3, 1).unwrap();
    let d = Image::from_vec(3, 1, vec![0.0f32, f32::NAN, -1.0]).unwrap();
    assert!(backproject_points(&d, &k).unwrap().is_empty());
}

#[test]
fn size_mismatch_and_bad_intrinsics_error() {
    let k = Intrinsics::default_vga();
    assert!(backproject(&Image::new(320, 240, 1u16), &k).is_err());
    let bad = Intrinsics { fx: 0.0, ..k };
    assert!(backproject_points(&Image::new(640, 480, 1u16), &bad).is_err());
}

#[test]
fn normals_of_planes() {
    let k = Intrinsics::new(300.0, 300.0, 31.5, 23.5, 64, 48).unwrap();
    // Plane n·p = c with n tilted, facing the camera: depth z(u, v) = c / (n·ray(u, v)).
    let n = [0.3f64, -0.2, -1.0];
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let n = n.map(|x| x / len);
    let c = -0.6 * n[2].abs();
    let depth = Image::from_fn(64, 48, |u, v| {
        let r = k.ray(u as f64, v as f64);
        (c / (n[0] * r[0] + n[1] * r[1] + n[2] * r[2])) as f32
    });
    let normals = normals_from_points(&backproject(&depth, &k).unwrap());
    for (u, v, q) in normals.pixels() {
        if u == 0 || v == 0 || u == 63 || v == 47 {
            assert_eq!(*q, [0.0; 3], "border must be zero");
            continue;
        }
        for i in 0..3 {
            assert!((q[i] as f64 - n[i]).abs() < 1e-3, "({u},{v}) {q:?} vs {n:?}");
        }
    }
    // A fronto-parallel plane faces the camera: (0, 0, -1).
    let flat =
        normals_from_points(&backproject(&Image::new(8, 8, 500u16), &k.scaled(8, 8).unwrap()).unwrap());
    assert_eq!(flat.get(3, 3), Some(&[0.0, 0.0, -1.0]));
}

#[test]
fn normals_zero_next_to_missing_depth() {
    let k = Intrinsics::new(100.0, 100.0, 4.5, 4.5, 10, 10).unwrap();
    let mut d = Image::new(10, 10, 800u16);
    d.set(5, 5, 0);
    let n = normals_from_points(&backproject(&d, &k).unwrap());
    for (u, v) in [(5, 5), (4, 5), (6, 5), (5, 4), (5, 6)] {
        assert_eq!(n.get(u, v), Some(&[0.0; 3]), "({u},{v})");
    }
    assert_ne!(n.get(4, 4), Some(&[0.0; 3]));
}
