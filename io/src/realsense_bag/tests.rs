//! RealSense bags built record by record: a two-camera scene registered against the colour
//! camera's own depth, and each way a bag can lack what registration needs.

use super::*;
use crate::ros1_msgs::tests::{header, string};
use crate::rosbag::tests::{bag, chunk, connection, message};
use sharpy_geometry::{Intrinsics, RasterOptions, Rasterizer, TriMesh};

const DEPTH: &str = "/device_0/sensor_0/Depth_0";
const COLOR: &str = "/device_0/sensor_1/Color_0";

fn image_msg(sec: u32, w: u32, h: u32, encoding: &str, bpp: u32, data: &[u8]) -> Vec<u8> {
    let mut b = header(sec, "");
    b.extend(h.to_le_bytes());
    b.extend(w.to_le_bytes());
    b.extend(string(encoding));
    b.push(0);
    b.extend((w * bpp).to_le_bytes());
    b.extend((data.len() as u32).to_le_bytes());
    b.extend(data);
    b
}

fn info_msg(k: &Intrinsics, d: [f64; 5]) -> Vec<u8> {
    let mut b = header(0, "");
    b.extend(k.height.to_le_bytes());
    b.extend(k.width.to_le_bytes());
    b.extend(string("Brown Conrady"));
    b.extend(5u32.to_le_bytes());
    let km = [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0];
    for v in d
        .iter()
        .chain(&km)
        .chain(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])
    {
        b.extend(v.to_le_bytes());
    }
    for v in [0.0f64; 12] {
        b.extend(v.to_le_bytes());
    }
    b.extend([0u8; 4 * 6 + 1]);
    b
}

fn tf_msg(t: [f64; 3], q: [f64; 4]) -> Vec<u8> {
    t.iter().chain(&q).flat_map(|v| v.to_le_bytes()).collect()
}

/// The pieces of a bag; each test leaves out or spoils one.
struct Parts {
    depth_k: Intrinsics,
    color_k: Intrinsics,
    depth_tf: Vec<u8>,
    color_tf: Vec<u8>,
    units: Option<f32>,
    depth_images: Vec<Vec<u8>>,
    color_images: Vec<Vec<u8>>,
}

impl Parts {
    fn bag(&self, compression: &str) -> Vec<u8> {
        let mut r = Vec::new();
        let topics = [
            (0, format!("{DEPTH}/image/data"), "sensor_msgs/Image"),
            (1, format!("{COLOR}/image/data"), "sensor_msgs/Image"),
            (2, format!("{DEPTH}/info/camera_info"), "sensor_msgs/CameraInfo"),
            (3, format!("{COLOR}/info/camera_info"), "sensor_msgs/CameraInfo"),
            (4, format!("{DEPTH}/tf/0"), "geometry_msgs/Transform"),
            (5, format!("{COLOR}/tf/0"), "geometry_msgs/Transform"),
            (
                6,
                "/device_0/sensor_0/option/Depth_Units/value".into(),
                "std_msgs/Float32",
            ),
            (7, "/file_version".into(), "std_msgs/UInt32"),
        ];
        for (id, topic, ty) in &topics {
            r.extend(connection(*id, topic, ty));
        }
        r.extend(message(7, 0, &3u32.to_le_bytes()));
        if let Some(u) = self.units {
            r.extend(message(6, 0, &u.to_le_bytes()));
        }
        r.extend(message(2, 0, &info_msg(&self.depth_k, [0.0; 5])));
        r.extend(message(3, 0, &info_msg(&self.color_k, [0.0; 5])));
        // As librealsense writes them: each stream's extrinsic after its first image.
        for (i, (d, c)) in self.depth_images.iter().zip(&self.color_images).enumerate() {
            r.extend(message(0, 10 + i as u32, d));
            if i == 0 && !self.depth_tf.is_empty() {
                r.extend(message(4, 10, &self.depth_tf));
            }
            r.extend(message(1, 10 + i as u32, c));
            if i == 0 && !self.color_tf.is_empty() {
                r.extend(message(5, 10, &self.color_tf));
            }
        }
        bag(&[chunk(compression, &r)])
    }
}

fn write(name: &str, bytes: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sharpy-realsense-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn read(path: &Path, opts: RealSenseBagOptions) -> (Vec<Frame>, Option<IoError>) {
    let mut r = RealSenseBagReader::open(path, opts).unwrap();
    let mut frames = Vec::new();
    loop {
        match r.next_frame() {
            Ok(Some(f)) => frames.push(f),
            Ok(None) => return (frames, None),
            Err(e) => return (frames, Some(e)),
        }
    }
}

/// A wall with a ball before it, seen by a depth camera 2.5 cm left of the colour camera and
/// turned 1° about y; its depth in units of 0.25 mm, and the colour camera's own depth.
fn scene() -> (Parts, Image<u16>) {
    let color_k = Intrinsics::new(300.0, 300.0, 160.0, 120.0, 320, 240).unwrap();
    let depth_k = Intrinsics::new(220.0, 221.0, 128.3, 95.6, 256, 192).unwrap();
    let mut scene = TriMesh::quad([
        [-1.5, -1.0, 1.1],
        [1.5, -1.0, 1.1],
        [1.5, 1.0, 1.1],
        [-1.5, 1.0, 1.1],
    ]);
    scene.append(&TriMesh::uv_sphere([0.0, 0.0, 0.55], 0.1, 32, 48));
    let a = 1f64.to_radians();
    let (s, c) = a.sin_cos();
    let depth_to_color =
        Extrinsic::new([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], [0.025, 0.0, 0.0]).unwrap();
    let color_to_depth = depth_to_color.inverse();
    let seen_by_depth: Vec<[f32; 3]> = scene
        .vertices
        .iter()
        .map(|p| color_to_depth.apply(p.map(f64::from)).map(|v| v as f32))
        .collect();
    let mut raster = Rasterizer::new(RasterOptions::default());
    let depth_mm = raster
        .render(&seen_by_depth, &scene.triangles, &depth_k)
        .unwrap()
        .depth_mm();
    let truth = raster
        .render(&scene.vertices, &scene.triangles, &color_k)
        .unwrap()
        .depth_mm();
    let units: Vec<u8> = depth_mm
        .data()
        .iter()
        .flat_map(|d| (d * 4).to_le_bytes())
        .collect();
    let rgb = vec![90u8; 320 * 240 * 3];
    // The depth stream is the group's reference (identity); the colour's tf is depth → colour
    // as a quaternion: a turn of 1° about y.
    let half = a / 2.0;
    let parts = Parts {
        depth_k,
        color_k,
        depth_tf: tf_msg([0.0; 3], [0.0, 0.0, 0.0, 1.0]),
        color_tf: tf_msg([0.025, 0.0, 0.0], [0.0, half.sin(), 0.0, half.cos()]),
        units: Some(0.00025),
        depth_images: (0..3)
            .map(|i| image_msg(10 + i, 256, 192, "mono16", 2, &units))
            .collect(),
        color_images: (0..3)
            .map(|i| image_msg(10 + i, 320, 240, "rgb8", 3, &rgb))
            .collect(),
    };
    (parts, truth)
}

#[test]
fn a_realsense_bag_gives_depth_registered_to_colour() {
    let (parts, truth) = scene();
    for compression in ["none", "lz4", "bz2"] {
        let path = write(&format!("scene_{compression}.bag"), &parts.bag(compression));
        let (frames, err) = read(&path, RealSenseBagOptions::default());
        assert!(err.is_none(), "{compression}: {err:?}");
        assert_eq!(frames.len(), 3, "{compression}");
        let f = &frames[2];
        assert_eq!((f.index, f.timestamp_ns), (2, 12_000_000_000));
        assert_eq!(f.intrinsics, parts.color_k);
        let mut errors: Vec<i32> = Vec::new();
        for y in 2..238 {
            for x in 2..318 {
                let (r, t) = (*f.depth.get(x, y).unwrap(), *truth.get(x, y).unwrap());
                if r > 0 && t > 0 {
                    errors.push((i32::from(r) - i32::from(t)).abs());
                }
            }
        }
        errors.sort_unstable();
        assert!(errors.len() > 60_000, "{} pixels compared", errors.len());
        assert!(
            errors[errors.len() / 2] <= 1,
            "median {} mm",
            errors[errors.len() / 2]
        );
    }
}

#[test]
fn a_bag_without_what_registration_needs_is_refused_saying_what_it_has() {
    let (good, _) = scene();
    let no_depth = Parts {
        depth_images: Vec::new(),
        color_images: Vec::new(),
        ..scene().0
    };
    let e = read(
        &write("no_images.bag", &no_depth.bag("none")),
        RealSenseBagOptions::default(),
    )
    .1;
    let e = e.expect("refused").to_string();
    assert!(
        e.contains("no colour stream")
            && e.contains("no depth stream")
            && e.contains("/device_0/sensor_0/Depth_0/info/camera_info (sensor_msgs/CameraInfo)"),
        "{e}"
    );

    let no_tf = Parts {
        color_tf: Vec::new(),
        ..scene().0
    };
    let e = read(
        &write("no_tf.bag", &no_tf.bag("none")),
        RealSenseBagOptions::default(),
    )
    .1;
    let e = e.expect("refused").to_string();
    assert!(
        e.contains("no /device_0/sensor_1/Color_0/tf/<group>") && e.contains("topics:"),
        "{e}"
    );

    let bad_tf = Parts {
        color_tf: tf_msg([0.025, 0.0, 0.0], [0.0, 0.3, 0.0, 1.0]),
        ..scene().0
    };
    let e = read(
        &write("bad_tf.bag", &bad_tf.bag("none")),
        RealSenseBagOptions::default(),
    )
    .1;
    let e = e.expect("refused").to_string();
    assert!(e.contains("Color_0/tf/0") && e.contains("not a rotation"), "{e}");

    let nan_tf = Parts {
        color_tf: tf_msg([f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
        ..scene().0
    };
    let e = read(
        &write("nan_tf.bag", &nan_tf.bag("none")),
        RealSenseBagOptions::default(),
    )
    .1;
    let e = e.expect("refused").to_string();
    assert!(e.contains("Color_0/tf/0") && e.contains("not finite"), "{e}");

    // No depth unit: refused unless the source is told the camera's scale.
    let no_units = Parts {
        units: None,
        ..scene().0
    };
    let path = write("no_units.bag", &no_units.bag("none"));
    let e = read(&path, RealSenseBagOptions::default())
        .1
        .expect("refused")
        .to_string();
    assert!(e.contains("Depth_Units") && e.contains("depth_unit_m"), "{e}");
    let opts = RealSenseBagOptions {
        depth_unit_m: Some(0.00025),
        ..Default::default()
    };
    let (frames, err) = read(&path, opts);
    assert!(err.is_none() && frames.len() == 3, "{err:?}");
    assert_eq!(
        frames[0].depth.data(),
        read(
            &write("good.bag", &good.bag("none")),
            RealSenseBagOptions::default()
        )
        .0[0]
            .depth
            .data()
    );
}

#[test]
fn lens_distortion_is_refused_naming_the_stream() {
    let (parts, _) = scene();
    let mut bytes = parts.bag("none");
    // The colour camera_info's k1, written as 0.0: make it 0.1.
    let zero_d = info_msg(&parts.color_k, [0.0; 5]);
    let with_d = info_msg(&parts.color_k, [0.1, 0.0, 0.0, 0.0, 0.0]);
    let at = bytes
        .windows(zero_d.len())
        .position(|w| w == zero_d.as_slice())
        .unwrap();
    bytes[at..at + zero_d.len()].copy_from_slice(&with_d);
    let e = read(&write("distorted.bag", &bytes), RealSenseBagOptions::default()).1;
    let e = e.expect("refused").to_string();
    assert!(
        e.contains("Color_0/info/camera_info") && e.contains("distortion"),
        "{e}"
    );
}

#[test]
fn a_cut_bag_gives_its_frames_then_the_error() {
    let (parts, _) = scene();
    let bytes = parts.bag("none");
    // Cut inside the last colour image: two whole frames before it.
    let (frames, err) = read(
        &write("cut.bag", &bytes[..bytes.len() - 1000]),
        RealSenseBagOptions::default(),
    );
    let e = err.expect("cut").to_string();
    assert!(e.contains("truncated ROS bag"), "{e}");
    assert!(frames.len() <= 2, "{}", frames.len());
}

#[test]
fn a_camera_that_changes_mode_mid_recording_is_refused() {
    let (parts, _) = scene();
    let mut bytes = parts.bag("none");
    // A second colour camera_info with another focal length after the frames, then one more frame.
    let other = Intrinsics::new(310.0, 300.0, 160.0, 120.0, 320, 240).unwrap();
    let mut more = message(3, 20, &info_msg(&other, [0.0; 5]));
    more.extend(message(0, 21, &parts.depth_images[0]));
    bytes.extend(chunk("none", &more));
    let (frames, err) = read(&write("mode_change.bag", &bytes), RealSenseBagOptions::default());
    let e = err.expect("refused").to_string();
    assert!(
        e.contains("Color_0/info/camera_info") && e.contains("intrinsics changed"),
        "{e}"
    );
    assert_eq!(frames.len(), 3, "the frames before the change are delivered");
}
