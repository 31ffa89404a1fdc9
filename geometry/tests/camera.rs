//! Intrinsics, projection conventions and the Image type.

use sharpy_geometry::{GeometryError, Image, Intrinsics};

#[test]
fn project_unproject_round_trip() {
    let k = Intrinsics::new(612.3, 598.1, 321.7, 243.2, 640, 480).unwrap();
    for &(u, v, z) in &[
        (0.0, 0.0, 0.3),
        (639.0, 479.0, 2.0),
        (321.7, 243.2, 1.0),
        (100.25, 400.5, 0.01),
    ] {
        let p = k.unproject(u, v, z);
        let uv = k.project(p).unwrap();
        assert!(
            (uv[0] - u).abs() < 1e-9 && (uv[1] - v).abs() < 1e-9,
            "{uv:?} vs {u},{v}"
        );
        assert!((p[2] - z).abs() < 1e-15);
    }
    // The principal point is the optical axis.
    assert_eq!(k.project([0.0, 0.0, 1.0]), Some([321.7, 243.2]));
}

#[test]
fn project_rejects_points_behind_and_non_finite() {
    let k = Intrinsics::default_vga();
    assert_eq!(k.project([0.0, 0.0, 0.0]), None);
    assert_eq!(k.project([0.1, 0.0, -1.0]), None);
    assert_eq!(k.project([f64::NAN, 0.0, 1.0]), None);
    assert_eq!(k.project([0.0, 0.0, f64::INFINITY]), None);
}

#[test]
fn pixel_centre_convention() {
    let k = Intrinsics::default_vga();
    // Image centre = principal point = between pixels 319 and 320.
    assert_eq!(k.project([0.0, 0.0, 1.0]), Some([319.5, 239.5]));
    assert_eq!(k.pixel_of([0.0, 0.0]), Some((0, 0)));
    assert_eq!(k.pixel_of([-0.49, 479.49]), Some((0, 479)));
    assert_eq!(k.pixel_of([639.6, 0.0]), None);
    assert!(k.contains([-0.5, -0.5]) && !k.contains([639.5, 0.0]));
}

#[test]
fn invalid_intrinsics_are_typed_errors() {
    let field = |r: Result<Intrinsics, GeometryError>| match r {
        Err(GeometryError::InvalidIntrinsics { field, .. }) => field,
        other => panic!("expected InvalidIntrinsics, got {other:?}"),
    };
    assert_eq!(field(Intrinsics::new(0.0, 600.0, 319.5, 239.5, 640, 480)), "fx");
    assert_eq!(field(Intrinsics::new(600.0, -1.0, 319.5, 239.5, 640, 480)), "fy");
    assert_eq!(
        field(Intrinsics::new(f64::NAN, 600.0, 319.5, 239.5, 640, 480)),
        "fx"
    );
    assert_eq!(
        field(Intrinsics::new(600.0, 600.0, f64::INFINITY, 239.5, 640, 480)),
        "cx"
    );
    assert_eq!(
        field(Intrinsics::new(600.0, 600.0, 319.5, f64::NAN, 640, 480)),
        "cy"
    );
    assert_eq!(
        field(Intrinsics::new(600.0, 600.0, 319.5, 239.5, 0, 480)),
        "width"
    );
    assert_eq!(
        field(Intrinsics::new(600.0, 600.0, 319.5, 239.5, 640, 0)),
        "height"
    );
    assert!(Intrinsics::default_vga().validate().is_ok());
    let msg = Intrinsics::new(-3.0, 600.0, 0.0, 0.0, 1, 1)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("fx") && msg.contains("-3"), "{msg}");
}

#[test]
fn scaled_keeps_the_image_centre() {
    let k = Intrinsics::default_vga();
    let h = k.scaled(320, 240).unwrap();
    assert_eq!(
        (h.fx, h.fy, h.cx, h.cy, h.width, h.height),
        (300.0, 300.0, 159.5, 119.5, 320, 240)
    );
    // A point projects to the same place in image-edge units at both resolutions.
    let p = [0.05, -0.03, 0.7];
    let (a, b) = (k.project(p).unwrap(), h.project(p).unwrap());
    assert!(((a[0] + 0.5) / 640.0 - (b[0] + 0.5) / 320.0).abs() < 1e-12);
    assert!(((a[1] + 0.5) / 480.0 - (b[1] + 0.5) / 240.0).abs() < 1e-12);
    assert!(k.scaled(0, 240).is_err());
}

#[test]
fn image_basics() {
    let mut img = Image::new(3, 2, 0u8);
    assert_eq!(img.size(), (3, 2));
    assert_eq!(img.len(), 6);
    assert!(img.set(2, 1, 7));
    assert!(!img.set(3, 0, 1));
    assert_eq!(img.get(2, 1), Some(&7));
    assert_eq!(img.get(0, 2), None);
    assert_eq!(img.index(2, 1), Some(5));
    assert_eq!(img.row(1), Some(&[0, 0, 7][..]));
    assert_eq!(img.row(2), None);
    *img.get_mut(0, 0).unwrap() = 1;
    let doubled = img.map(|&p| p as u32 * 2);
    assert_eq!(doubled.data(), &[2, 0, 0, 0, 0, 14]);
    let coords: Vec<_> = img
        .pixels()
        .filter(|(_, _, p)| **p != 0)
        .map(|(x, y, _)| (x, y))
        .collect();
    assert_eq!(coords, vec![(0, 0), (2, 1)]);
    assert_eq!(
        Image::from_fn(2, 2, |x, y| x + 10 * y).into_data(),
        vec![0, 1, 10, 11]
    );
    assert!(matches!(
        Image::from_vec(2, 2, vec![0u8; 3]),
        Err(GeometryError::ImageDataLength { .. })
    ));
    let empty = Image::new(0, 5, 0.0f32);
    assert!(empty.is_empty() && empty.get(0, 0).is_none() && empty.pixels().count() == 0);
    assert!(img.check_size("x", 3, 2).is_ok() && img.check_size("x", 2, 3).is_err());
}
