//! A folder whose depth is the depth camera's own (another size, its own units) with a
//! `calibration.json`: frames come out registered onto the colour grid, matching what the colour
//! camera itself would have measured.

use sharpy_geometry::{Image, Intrinsics, RasterOptions, Rasterizer, TriMesh};
use sharpy_io::H2oFolder;
use sharpy_io::png::{write_color_png, write_depth_png};
use std::path::PathBuf;

const CALIBRATION: &str = r#"{
    "color": {"fx": 915.0, "fy": 912.0, "cx": 641.3, "cy": 358.7, "width": 1280, "height": 720},
    "depth": {"fx": 505.0, "fy": 507.0, "cx": 321.2, "cy": 243.9, "width": 640, "height": 480},
    "depth_to_color": {"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "translation": [0.025, 0, 0]},
    "depth_unit_m": 0.00025
}"#;

fn folder(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("rgb")).expect("creating the test folder");
    std::fs::create_dir_all(dir.join("depth")).expect("creating the test folder");
    dir
}

#[test]
fn a_calibrated_folder_gives_depth_registered_to_colour() {
    let color = Intrinsics::new(915.0, 912.0, 641.3, 358.7, 1280, 720).unwrap();
    let depth_k = Intrinsics::new(505.0, 507.0, 321.2, 243.9, 640, 480).unwrap();
    let mut scene = TriMesh::quad([
        [-1.5, -1.0, 1.1],
        [1.5, -1.0, 1.1],
        [1.5, 1.0, 1.1],
        [-1.5, 1.0, 1.1],
    ]);
    scene.append(&TriMesh::uv_sphere([0.0, 0.0, 0.55], 0.1, 32, 48));
    // The depth camera sits 2.5 cm to the colour camera's left (p_c = p_d + t, t = +2.5 cm x).
    let seen_by_depth: Vec<[f32; 3]> = scene
        .vertices
        .iter()
        .map(|p| [p[0] - 0.025, p[1], p[2]])
        .collect();
    let mut raster = Rasterizer::new(RasterOptions::default());
    let depth_mm = raster
        .render(&seen_by_depth, &scene.triangles, &depth_k)
        .unwrap()
        .depth_mm();
    let truth = raster
        .render(&scene.vertices, &scene.triangles, &color)
        .unwrap()
        .depth_mm();
    // Written in a unit of 0.25 mm (a camera whose depth scale is not 1 mm).
    let depth_units = Image::from_fn(640, 480, |x, y| depth_mm.get(x, y).unwrap().saturating_mul(4));
    let dir = folder("calibrated_folder");
    write_color_png(&dir.join("rgb/000000.png"), &Image::new(1280, 720, [90, 90, 90])).unwrap();
    write_depth_png(&dir.join("depth/000000.png"), &depth_units).unwrap();
    std::fs::write(dir.join("calibration.json"), CALIBRATION).unwrap();

    let f = H2oFolder::open(&dir).expect("the calibrated folder opens without cam_intrinsics.txt");
    assert_eq!(f.intrinsics(), color);
    let frame = f.read(0).expect("frame 0");
    assert_eq!(frame.depth.size(), (1280, 720));
    let mut errors: Vec<i32> = Vec::new();
    for y in 2..718 {
        for x in 2..1278 {
            let (r, t) = (*frame.depth.get(x, y).unwrap(), *truth.get(x, y).unwrap());
            if r > 0 && t > 0 {
                errors.push((i32::from(r) - i32::from(t)).abs());
            }
        }
    }
    errors.sort_unstable();
    assert!(errors.len() > 500_000, "{} pixels compared", errors.len());
    assert!(
        errors[errors.len() / 2] <= 1,
        "median {} mm",
        errors[errors.len() / 2]
    );

    // Depth of the colour camera's size with a calibration that says otherwise: refused, named.
    write_depth_png(&dir.join("depth/000000.png"), &Image::new(1280, 720, 1000u16)).unwrap();
    let e = f.read(0).expect_err("wrong size").to_string();
    assert!(
        e.contains("000000.png")
            && e.contains("the calibration gives the depth camera 640×480")
            && e.contains("calibration.json"),
        "{e}"
    );
}

#[test]
fn a_bad_calibration_refuses_the_folder_naming_the_field() {
    let dir = folder("badly_calibrated_folder");
    write_color_png(&dir.join("rgb/000000.png"), &Image::new(8, 8, [0, 0, 0])).unwrap();
    std::fs::write(
        dir.join("calibration.json"),
        CALIBRATION.replace("[[1, 0, 0], [0, 1, 0]", "[[1, 0, 0], [0, 1.2, 0]"),
    )
    .unwrap();
    let e = H2oFolder::open(&dir).expect_err("bad rotation").to_string();
    assert!(
        e.contains("calibration.json") && e.contains("depth_to_color") && e.contains("orthonormal"),
        "{e}"
    );
}

#[test]
fn another_datasets_file_names_and_jpeg_colour_are_read_by_pattern() {
    use sharpy_io::{FolderLayout, FramePattern};
    let dir = folder("patterned_folder");
    std::fs::create_dir_all(dir.join("color")).unwrap();
    std::fs::write(dir.join("cam_intrinsics.txt"), "30 31 15.5 11.5 32 24").unwrap();
    for n in [0u32, 1, 2] {
        let rgb = image::RgbImage::from_fn(32, 24, |x, y| {
            image::Rgb([(8 * x) as u8, (10 * y) as u8, (50 * n) as u8])
        });
        rgb.save(dir.join(format!("color/color_{n:04}.jpeg"))).unwrap();
        write_depth_png(
            &dir.join(format!("depth/depth_{n:04}.png")),
            &Image::new(32, 24, 700 + n as u16),
        )
        .unwrap();
    }
    // A file of another name in the colour folder is not a frame.
    std::fs::write(dir.join("color/notes.txt"), "not a frame").unwrap();
    let layout = FolderLayout {
        color: FramePattern::parse("color/color_{n:04}.jpeg").unwrap(),
        depth: FramePattern::parse("depth/depth_{n:04}.png").unwrap(),
    };
    let f = H2oFolder::open_with(&dir, layout).expect("opens");
    assert_eq!(f.numbers(), &[0, 1, 2]);
    let frame = f.read(2).expect("frame 2");
    assert_eq!(frame.color.size(), (32, 24));
    assert_eq!(*frame.depth.get(3, 3).unwrap(), 702);
    // JPEG is lossy: the colour is near what was written.
    let px = frame.color.get(16, 12).unwrap();
    assert!(
        (i32::from(px[0]) - 128).abs() <= 12 && (i32::from(px[2]) - 100).abs() <= 12,
        "{px:?}"
    );
    // The H2O layout finds nothing here, and says what it looked for.
    let e = H2oFolder::open(&dir).expect_err("no rgb/").to_string();
    assert!(e.contains("rgb"), "{e}");
}
