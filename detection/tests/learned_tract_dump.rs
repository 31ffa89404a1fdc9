//! The tract side of `training/check_onnx.py --tract-bin`: runs an ONNX detector through the
//! `network` node's own loader ([`NetworkModel`]) on a `.npy` input and writes its outputs as `.npy`.
//!
//! Not a test of its own (ignored; it needs files): `training/tract_run.sh MODEL INPUT OUT_DIR [DEPTH]`
//! sets `SHARPY_TRACT_DUMP="MODEL;INPUT;OUT_DIR[;DEPTH]"` and runs it with `--ignored`, and check_onnx.py
//! compares `logits.npy` and `correspondence.npy` with onnxruntime's (≤ 1e-4).

use sharpy_detection::network::model::{NetworkModel, RawOutputs};
use std::path::Path;

/// Reads a little-endian f32, C-order `.npy` file (format 1.0 or 2.0): (shape, values).
fn read_npy(path: &Path) -> Result<(Vec<usize>, Vec<f32>), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let bad = |why: &str| format!("{}: not a float32 .npy file ({why})", path.display());
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad("no magic"));
    }
    let (len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        _ => return Err(bad("unknown version")),
    };
    let header = bytes
        .get(start..start + len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| bad("header"))?;
    if !header.contains("'descr': '<f4'") || !header.contains("'fortran_order': False") {
        return Err(bad(&format!("header {header:?}; expected '<f4', C order")));
    }
    let shape_text = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| bad("no shape"))?;
    let shape = shape_text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| bad("shape")))
        .collect::<Result<Vec<_>, _>>()?;
    let data = &bytes[start + len..];
    let n: usize = shape.iter().product();
    if data.len() != 4 * n {
        return Err(bad(&format!("{} data bytes for shape {shape:?}", data.len())));
    }
    let values = data
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok((shape, values))
}

/// Writes a little-endian f32, C-order `.npy` file (format 1.0).
fn write_npy(path: &Path, shape: &[usize], values: &[f32]) -> Result<(), String> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let comma = if shape.len() == 1 { "," } else { "" };
    let mut header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}{comma}), }}",
        dims.join(", ")
    );
    // Magic (6) + version (2) + length (2) + header + '\n' is a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(path, out).map_err(|e| format!("{}: {e}", path.display()))
}

#[test]
#[ignore = "a tool for training/check_onnx.py (training/tract_run.sh): needs SHARPY_TRACT_DUMP"]
fn dump_outputs() {
    let spec = std::env::var("SHARPY_TRACT_DUMP")
        .expect("SHARPY_TRACT_DUMP=\"MODEL;INPUT.npy;OUT_DIR[;DEPTH.npy]\"");
    let parts: Vec<&str> = spec.split(';').collect();
    let (model, input, out, depth) = match parts[..] {
        [m, i, o] => (m, i, o, None),
        [m, i, o, d] => (m, i, o, Some(d)),
        _ => panic!("SHARPY_TRACT_DUMP={spec:?}: expected \"MODEL;INPUT.npy;OUT_DIR[;DEPTH.npy]\""),
    };
    let (shape, image) = read_npy(Path::new(input)).unwrap_or_else(|e| panic!("{e}"));
    let [1, 3, height, width] = shape[..] else {
        panic!("{input}: shape {shape:?}; expected [1, 3, H, W]");
    };
    let net = NetworkModel::load(Path::new(model), width, height).unwrap_or_else(|e| panic!("{e}"));
    let plane = depth.map(|d| {
        let (shape, plane) = read_npy(Path::new(d)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(shape, [1, 1, height, width], "{d}: shape");
        plane
    });
    let out = Path::new(out);
    match net
        .run(&image, plane.as_deref())
        .unwrap_or_else(|e| panic!("{model}: {e}"))
    {
        RawOutputs::Dense {
            logits,
            correspondence,
        } => {
            for (name, p) in [("logits", &logits), ("correspondence", &correspondence)] {
                write_npy(
                    &out.join(format!("{name}.npy")),
                    &[1, p.channels, p.height, p.width],
                    &p.data,
                )
                .unwrap_or_else(|e| panic!("{e}"));
            }
        }
        RawOutputs::Yolact { .. } => {
            panic!("{model}: a yolact-layout model; check_onnx.py checks dense ones")
        }
    }
}

#[test]
fn npy_round_trip() {
    let dir = std::env::temp_dir().join(format!("sharpy-npy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("x.npy");
    let values: Vec<f32> = (0..24).map(|i| i as f32 * 0.5 - 3.0).collect();
    write_npy(&path, &[1, 2, 3, 4], &values).expect("write");
    let (shape, back) = read_npy(&path).expect("read");
    assert_eq!(shape, vec![1, 2, 3, 4]);
    assert_eq!(back, values);
    std::fs::remove_dir_all(&dir).ok();
}
