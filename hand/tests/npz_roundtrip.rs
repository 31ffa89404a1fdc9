//! `.npz` saving and loading: exact round trip of the built-in hand, the alternative encodings
//! (sparse regressor, smplx posedirs, f32, Fortran order), and an error naming the array for
//! every kind of corrupt file — never a panic.

use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::npy::{NpyArray, NpyData, parse_npy, write_npy_f64, write_npy_i64};
use sharpy_hand::npz::{load_npz, load_npz_bytes, save_npz, save_npz_bytes};
use sharpy_hand::{ModelError, Side};
use std::collections::BTreeMap;
use std::io::{Cursor, Read, Write};
use std::path::Path;

fn entries(bytes: &[u8]) -> BTreeMap<String, Vec<u8>> {
    let mut z = zip::ZipArchive::new(Cursor::new(bytes)).expect("reading the npz");
    let mut out = BTreeMap::new();
    for i in 0..z.len() {
        let mut f = z.by_index(i).expect("reading the npz");
        let mut data = Vec::new();
        f.read_to_end(&mut data).expect("reading the npz");
        out.insert(f.name().trim_end_matches(".npy").to_string(), data);
    }
    out
}

fn pack(arrays: &BTreeMap<String, Vec<u8>>, stored: bool) -> Vec<u8> {
    let mut w = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let method = if stored {
        zip::CompressionMethod::Stored
    } else {
        zip::CompressionMethod::Deflated
    };
    let opts = zip::write::SimpleFileOptions::default().compression_method(method);
    for (name, data) in arrays {
        w.start_file(format!("{name}.npy"), opts)
            .expect("writing the npz");
        w.write_all(data).expect("writing the npz");
    }
    w.finish().expect("writing the npz").into_inner()
}

fn load(arrays: &BTreeMap<String, Vec<u8>>) -> Result<sharpy_hand::HandModel, ModelError> {
    load_npz_bytes(&pack(arrays, true), Path::new("test.npz"), Side::Right)
}

#[test]
fn save_then_load_is_identical() {
    for side in [Side::Right, Side::Left] {
        let m = builtin_hand(side);
        let path = std::env::temp_dir().join(format!("sharpy_builtin_{}.npz", side.name()));
        save_npz(&m, &path).unwrap();
        let back = load_npz(&path, side).unwrap();
        assert_eq!(back, m);
        let _ = std::fs::remove_file(&path);
    }
}

#[test]
fn alternative_encodings_load_the_same_model() {
    let m = builtin_hand(Side::Right);
    let base = entries(&save_npz_bytes(&m).unwrap());
    let nv = m.num_vertices();

    // Stored (not deflated) entries.
    assert_eq!(load(&base).unwrap(), m);

    // Sparse regressor: CSR, CSC and COO.
    let mut data = Vec::new();
    let mut rows = Vec::new();
    let mut cols = Vec::new();
    let mut indptr = vec![0i64];
    for (j, row) in m.j_regressor.iter().enumerate() {
        for &(v, w) in row {
            data.push(w);
            rows.push(j as i64);
            cols.push(v as i64);
        }
        indptr.push(data.len() as i64);
    }
    let mut csr = base.clone();
    csr.remove("J_regressor");
    csr.insert("J_regressor_data".into(), write_npy_f64(&[data.len()], &data));
    csr.insert("J_regressor_indices".into(), write_npy_i64(&[cols.len()], &cols));
    csr.insert("J_regressor_indptr".into(), write_npy_i64(&[17], &indptr));
    csr.insert("J_regressor_shape".into(), write_npy_i64(&[2], &[16, nv as i64]));
    assert_eq!(load(&csr).unwrap(), m);

    let mut order: Vec<usize> = (0..data.len()).collect();
    order.sort_by_key(|&k| (cols[k], rows[k]));
    let mut cptr = vec![0i64; nv + 1];
    for &k in &order {
        cptr[cols[k] as usize + 1] += 1;
    }
    for v in 0..nv {
        cptr[v + 1] += cptr[v];
    }
    let mut csc = base.clone();
    csc.remove("J_regressor");
    let cdata: Vec<f64> = order.iter().map(|&k| data[k]).collect();
    let crow: Vec<i64> = order.iter().map(|&k| rows[k]).collect();
    csc.insert("J_regressor_data".into(), write_npy_f64(&[cdata.len()], &cdata));
    csc.insert("J_regressor_indices".into(), write_npy_i64(&[crow.len()], &crow));
    csc.insert("J_regressor_indptr".into(), write_npy_i64(&[nv + 1], &cptr));
    assert_eq!(load(&csc).unwrap(), m);

    let mut coo = base.clone();
    coo.remove("J_regressor");
    coo.insert("J_regressor_data".into(), write_npy_f64(&[data.len()], &data));
    coo.insert("J_regressor_row".into(), write_npy_i64(&[rows.len()], &rows));
    coo.insert("J_regressor_col".into(), write_npy_i64(&[cols.len()], &cols));
    assert_eq!(load(&coo).unwrap(), m);

    // smplx's (135, V·3) posedirs.
    let mut flat = vec![0.0; 135 * nv * 3];
    for i in 0..nv * 3 {
        for p in 0..135 {
            flat[p * nv * 3 + i] = m.posedirs[i * 135 + p];
        }
    }
    let mut smplx = base.clone();
    smplx.insert("posedirs".into(), write_npy_f64(&[135, nv * 3], &flat));
    assert_eq!(load(&smplx).unwrap(), m);

    // MANO's uint32 "no parent" marker, no tip_vertices needed for 778 vertices is covered by
    // the error test below; here: the huge root marker.
    let mut kt = base.clone();
    let mut k: Vec<i64> = m.parents.iter().map(|&p| p as i64).collect();
    k[0] = 4_294_967_295;
    k.extend(0..16);
    kt.insert("kintree_table".into(), write_npy_i64(&[2, 16], &k));
    assert_eq!(load(&kt).unwrap(), m);
}

/// A hand-written `.npy` with the given descr, order and raw little-endian body.
fn raw_npy(descr: &str, fortran: bool, shape: &str, body: &[u8]) -> Vec<u8> {
    let mut h = format!(
        "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
        if fortran { "True" } else { "False" }
    );
    h.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(h.as_bytes());
    out.extend_from_slice(body);
    out
}

#[test]
fn npy_dtypes_and_orders() {
    // 2×3 f32 in Fortran order: column-major body 1,4,2,5,3,6 → row-major 1..6.
    let body: Vec<u8> = [1f32, 4., 2., 5., 3., 6.]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let a = parse_npy(&raw_npy("<f4", true, "(2, 3)", &body)).unwrap();
    assert_eq!(a.shape, vec![2, 3]);
    assert_eq!(a.data, NpyData::Float(vec![1., 2., 3., 4., 5., 6.]));
    // Big-endian f8, i4 with negatives, u4, u8.
    let be: Vec<u8> = [1.5f64, -2.0].iter().flat_map(|x| x.to_be_bytes()).collect();
    let a = parse_npy(&raw_npy(">f8", false, "(2,)", &be)).unwrap();
    assert_eq!(a.data, NpyData::Float(vec![1.5, -2.0]));
    let i4: Vec<u8> = [-1i32, 7].iter().flat_map(|x| x.to_le_bytes()).collect();
    let a: NpyArray = parse_npy(&raw_npy("<i4", false, "(2,)", &i4)).unwrap();
    assert_eq!(a.data, NpyData::Int(vec![-1, 7]));
    let u4: Vec<u8> = [u32::MAX, 3].iter().flat_map(|x| x.to_le_bytes()).collect();
    let a = parse_npy(&raw_npy("<u4", false, "(2,)", &u4)).unwrap();
    assert_eq!(a.data, NpyData::Int(vec![u32::MAX as i64, 3]));
    let u8b: Vec<u8> = [u64::MAX].iter().flat_map(|x| x.to_le_bytes()).collect();
    let a = parse_npy(&raw_npy("<u8", false, "(1,)", &u8b)).unwrap();
    assert_eq!(a.data, NpyData::Int(vec![i64::MAX]));
    // Unsupported dtypes and truncated bodies are errors.
    assert!(parse_npy(&raw_npy("<c16", false, "(1,)", &[0; 16])).is_err());
    assert!(parse_npy(&raw_npy("<f8", false, "(4,)", &[0; 8])).is_err());
    assert!(parse_npy(b"\x93NUMPY\x01\x00\xff\xff{").is_err());
    assert!(parse_npy(&raw_npy("<f8", false, "(18446744073709551615, 2)", &[])).is_err());
}

/// Expects an error that mentions `array`.
fn expect_err(arrays: &BTreeMap<String, Vec<u8>>, array: &str) {
    match load(arrays) {
        Ok(_) => panic!("corrupt `{array}` was accepted"),
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.contains(array), "error for `{array}` does not name it: {msg}");
            assert!(msg.contains("test.npz"), "error does not name the file: {msg}");
        }
    }
}

#[test]
fn every_corrupt_array_is_named() {
    let m = builtin_hand(Side::Right);
    let base = entries(&save_npz_bytes(&m).unwrap());
    let nv = m.num_vertices();
    let names = [
        "v_template",
        "f",
        "shapedirs",
        "posedirs",
        "J_regressor",
        "weights",
        "kintree_table",
        "hands_components",
        "hands_mean",
    ];
    for name in names {
        // Missing.
        let mut a = base.clone();
        a.remove(name);
        expect_err(&a, name);
        // Wrong shape.
        let mut a = base.clone();
        a.insert(name.into(), write_npy_f64(&[7], &[0.0; 7]));
        expect_err(&a, name);
        // Truncated body.
        let mut a = base.clone();
        let data = &base[name];
        a.insert(name.into(), data[..data.len() - 3].to_vec());
        expect_err(&a, name);
        // Garbage header.
        let mut a = base.clone();
        a.insert(name.into(), b"\x93NUMPY\x01\x00\x10\x00{'descr': 1}    ".to_vec());
        expect_err(&a, name);
    }
    // Non-finite values.
    for name in ["v_template", "shapedirs", "weights", "hands_mean"] {
        let mut a = base.clone();
        let mut bytes = base[name].clone();
        let n = bytes.len();
        bytes[n - 8..].copy_from_slice(&f64::NAN.to_le_bytes());
        a.insert(name.into(), bytes);
        expect_err(&a, name);
    }
    // Face index out of range, float faces.
    let mut a = base.clone();
    let mut f: Vec<i64> = m.faces.iter().flatten().map(|&i| i as i64).collect();
    f[5] = nv as i64;
    a.insert("f".into(), write_npy_i64(&[m.faces.len(), 3], &f));
    expect_err(&a, "f");
    let mut a = base.clone();
    a.insert("f".into(), write_npy_f64(&[1, 3], &[0.0, 1.0, 2.0]));
    expect_err(&a, "f");
    // Weights rows that do not sum to 1.
    let mut a = base.clone();
    let mut w: Vec<f64> = m.weights.iter().flatten().copied().collect();
    w[0] += 0.5;
    a.insert("weights".into(), write_npy_f64(&[nv, 16], &w));
    expect_err(&a, "weights");
    // Kinematic trees: child before parent, cycle, bad root, bad ids.
    for bad in [
        {
            let mut p: Vec<i64> = m.parents.iter().map(|&p| p as i64).collect();
            p[2] = 3;
            p
        },
        {
            let mut p: Vec<i64> = m.parents.iter().map(|&p| p as i64).collect();
            p[0] = 1;
            p
        },
        {
            let mut p: Vec<i64> = m.parents.iter().map(|&p| p as i64).collect();
            p[5] = -7;
            p
        },
    ] {
        let mut a = base.clone();
        let mut k = bad;
        k.extend(0..16);
        a.insert("kintree_table".into(), write_npy_i64(&[2, 16], &k));
        expect_err(&a, "kintree_table");
    }
    // Regressor row not summing to 1 and a sparse index out of range.
    let mut a = base.clone();
    a.insert(
        "J_regressor".into(),
        write_npy_f64(&[16, nv], &vec![0.5 / nv as f64; 16 * nv]),
    );
    expect_err(&a, "J_regressor");
    let mut a = base.clone();
    a.remove("J_regressor");
    a.insert("J_regressor_data".into(), write_npy_f64(&[1], &[1.0]));
    a.insert("J_regressor_row".into(), write_npy_i64(&[1], &[0]));
    a.insert("J_regressor_col".into(), write_npy_i64(&[1], &[nv as i64 + 3]));
    expect_err(&a, "J_regressor");
    // tip_vertices: out of range, and missing for a non-MANO vertex count.
    let mut a = base.clone();
    a.insert(
        "tip_vertices".into(),
        write_npy_i64(&[5], &[0, 1, 2, 3, nv as i64]),
    );
    expect_err(&a, "tip_vertices");
    let mut a = base.clone();
    a.remove("tip_vertices");
    expect_err(&a, "tip_vertices");
}

#[test]
fn truncated_and_corrupt_archives_never_panic() {
    let m = builtin_hand(Side::Right);
    let good = save_npz_bytes(&m).unwrap();
    let name = Path::new("test.npz");
    // Truncations at many lengths, and single-byte corruptions spread over the file.
    let mut cut = 0;
    while cut < good.len() {
        assert!(load_npz_bytes(&good[..cut], name, Side::Right).is_err());
        cut += 1 + cut / 3;
    }
    let mut state = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..300 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let mut bytes = good.clone();
        let pos = (state % bytes.len() as u64) as usize;
        bytes[pos] ^= 1 << (state >> 61);
        // Any outcome but a panic is fine (a flipped bit in padding still loads).
        let _ = load_npz_bytes(&bytes, name, Side::Right);
    }
    let err = load_npz(Path::new("/nonexistent/hand.npz"), Side::Right).unwrap_err();
    assert!(err.to_string().contains("/nonexistent/hand.npz"));
    let err = load_npz_bytes(b"not a zip", name, Side::Right).unwrap_err();
    assert!(matches!(err, ModelError::Format { .. }));
}

#[test]
fn numpy_written_file_loads() {
    // Written by numpy.savez_compressed: Fortran-order f4 vertices and f8 shapedirs, uint32
    // faces and kintree (root 2³²−1), smplx-layout posedirs, f4 components.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/numpy_tetra.npz");
    let m = load_npz(&path, Side::Left).unwrap();
    assert_eq!(m.side, Side::Left);
    assert_eq!(m.v_template[1], [0.05f32 as f64, 0.0, 0.0]);
    assert_eq!(m.faces[0], [0, 2, 1]);
    assert_eq!(m.parents, sharpy_hand::PARENTS);
    // C-order index (v=1, axis=2, k=3) of arange(V·3·10) is 1·30 + 2·10 + 3 = 53.
    assert!((m.shapedirs[(3 + 2) * 10 + 3] - 0.053).abs() < 1e-12);
    assert_eq!(m.tip_vertices, [1, 2, 3, 0, 1]);
    assert_eq!(m.j_regressor[5].len(), 4);
    assert_eq!(m.hands_components[46], 1.0);
}
