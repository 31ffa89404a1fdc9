//! Loading and saving MANO-format `.npz` models (a zip of `.npy` arrays), with every array's
//! presence, dtype, shape, finiteness and consistency checked; no panic on any input.
//!
//! # Accepted arrays
//!
//! | array | shape | dtype | notes |
//! |---|---|---|---|
//! | `v_template` | (V, 3) | float | |
//! | `f` | (F, 3) | int | indices in `0..V` |
//! | `shapedirs` | (V, 3, K), K ≥ 10 | float | the first 10 components are used |
//! | `posedirs` | (V, 3, 135) or (135, 3V) | float | the second is smplx's flattened layout |
//! | `J_regressor` | (16, V) | float | dense; or sparse, see below |
//! | `weights` | (V, 16) | float | rows sum to 1 (± 1e-3) |
//! | `kintree_table` | (2, 16) | int | row 0 parents, root −1 or ≥ 16 (MANO stores 2³²−1) |
//! | `hands_components` | (45, 45) | float | row = component |
//! | `hands_mean` | (45,) | float | |
//! | `tip_vertices` | (5,) | int | optional when V = 778 (MANO's thumb, index, middle, ring, pinky) |
//!
//! A sparse `J_regressor` is stored as `J_regressor_data` with either `J_regressor_indices` +
//! `J_regressor_indptr` (CSR when indptr has 17 entries, CSC when it has V + 1: scipy's
//! `csc_matrix` of the MANO pickle) or `J_regressor_row` + `J_regressor_col` (COO, summed).
//! An optional `J_regressor_shape` must be (16, V). Regressor rows must sum to 1 (± 1e-3).
//! The kinematic tree must be a tree whose parents come before their children.

use crate::error::ModelError;
use crate::model::{
    HandModel, MANO_TIP_VERTICES, NUM_BETAS, NUM_HAND_POSE, NUM_JOINTS, NUM_POSE_FEATURES, Side,
};
use crate::npy::{NpyArray, NpyData, parse_npy, write_npy_f64, write_npy_i32, write_npy_i64};
use sharpy_core::PerSide;
use std::collections::BTreeMap;
use std::io::{Cursor, Read, Write};
use std::path::Path;

/// The largest decompressed array accepted, bytes (guards against zip bombs: MANO's largest
/// array, `posedirs`, is 2.5 MB).
pub const MAX_ENTRY_BYTES: u64 = 64 << 20;
/// The most decompressed bytes accepted from one archive.
pub const MAX_ARCHIVE_BYTES: u64 = 256 << 20;

/// Arrays of an archive by name (without the `.npy` suffix).
pub(crate) type Arrays = BTreeMap<String, NpyArray>;

/// Loads a MANO-format `.npz` for `side`.
pub fn load_npz(path: impl AsRef<Path>, side: Side) -> Result<HandModel, ModelError> {
    let path = path.as_ref();
    let file = std::fs::File::open(path).map_err(|e| ModelError::io(path, e))?;
    let mut bytes = Vec::new();
    // One byte past the limit: a larger file is refused without reading it all.
    file.take(MAX_ARCHIVE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| ModelError::io(path, e))?;
    if bytes.len() as u64 > MAX_ARCHIVE_BYTES {
        return Err(ModelError::Format {
            path: path.to_path_buf(),
            format: "npz",
            message: format!(
                "the file is larger than the {} MiB accepted",
                MAX_ARCHIVE_BYTES >> 20
            ),
        });
    }
    load_npz_bytes(&bytes, path, side)
}

/// Loads a MANO-format `.npz` from memory; `name` is only used in error messages.
pub fn load_npz_bytes(bytes: &[u8], name: &Path, side: Side) -> Result<HandModel, ModelError> {
    let arrays = read_archive(bytes, name)?;
    model_from_arrays(&arrays, name, side)
}

/// Writes `model` as an `.npz` (deflated) that [`load_npz`] reads back identically.
pub fn save_npz(model: &HandModel, path: impl AsRef<Path>) -> Result<(), ModelError> {
    let path = path.as_ref();
    let bytes = save_npz_bytes(model).map_err(|e| match e {
        ModelError::Io { source, .. } => ModelError::io(path, source),
        other => other,
    })?;
    std::fs::write(path, bytes).map_err(|e| ModelError::io(path, e))
}

/// The `.npz` bytes of `model` (see [`save_npz`]).
pub fn save_npz_bytes(model: &HandModel) -> Result<Vec<u8>, ModelError> {
    let v = model.num_vertices();
    let mut entries: Vec<(&str, Vec<u8>)> = Vec::new();
    let flat3: Vec<f64> = model.v_template.iter().flatten().copied().collect();
    entries.push(("v_template", write_npy_f64(&[v, 3], &flat3)));
    let faces: Vec<i32> = model.faces.iter().flatten().map(|&i| i as i32).collect();
    entries.push(("f", write_npy_i32(&[model.faces.len(), 3], &faces)));
    entries.push(("shapedirs", write_npy_f64(&[v, 3, NUM_BETAS], &model.shapedirs)));
    entries.push((
        "posedirs",
        write_npy_f64(&[v, 3, NUM_POSE_FEATURES], &model.posedirs),
    ));
    let mut jreg = vec![0.0; NUM_JOINTS * v];
    for (j, row) in model.j_regressor.iter().enumerate() {
        for &(vi, w) in row {
            if let Some(slot) = jreg.get_mut(j * v + vi as usize) {
                *slot += w;
            }
        }
    }
    entries.push(("J_regressor", write_npy_f64(&[NUM_JOINTS, v], &jreg)));
    let weights: Vec<f64> = model.weights.iter().flatten().copied().collect();
    entries.push(("weights", write_npy_f64(&[v, NUM_JOINTS], &weights)));
    let mut kintree: Vec<i64> = model.parents.iter().map(|&p| p as i64).collect();
    kintree.extend((0..NUM_JOINTS as i64).collect::<Vec<_>>());
    entries.push(("kintree_table", write_npy_i64(&[2, NUM_JOINTS], &kintree)));
    entries.push((
        "hands_components",
        write_npy_f64(&[NUM_HAND_POSE, NUM_HAND_POSE], &model.hands_components),
    ));
    entries.push(("hands_mean", write_npy_f64(&[NUM_HAND_POSE], &model.hands_mean)));
    let tips: Vec<i64> = model.tip_vertices.iter().map(|&t| t as i64).collect();
    entries.push(("tip_vertices", write_npy_i64(&[5], &tips)));

    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .large_file(false);
    let io_err = |e: std::io::Error| ModelError::io(Path::new("<memory>"), e);
    for (name, data) in entries {
        zip.start_file(format!("{name}.npy"), options)
            .map_err(|e| io_err(std::io::Error::other(e)))?;
        zip.write_all(&data).map_err(io_err)?;
    }
    let cursor = zip.finish().map_err(|e| io_err(std::io::Error::other(e)))?;
    Ok(cursor.into_inner())
}

/// Reads every `.npy` member of a zip archive.
pub(crate) fn read_archive(bytes: &[u8], path: &Path) -> Result<Arrays, ModelError> {
    let format_err = |message: String| ModelError::Format {
        path: path.to_path_buf(),
        format: "npz",
        message,
    };
    let mut archive = zip::ZipArchive::new(Cursor::new(bytes)).map_err(|e| format_err(e.to_string()))?;
    let mut arrays = Arrays::new();
    let mut total = 0u64;
    for i in 0..archive.len() {
        let mut file = archive.by_index(i).map_err(|e| format_err(e.to_string()))?;
        if file.is_dir() {
            continue;
        }
        let name = file.name().to_string();
        let key = name.strip_suffix(".npy").unwrap_or(&name).to_string();
        let too_large = || {
            ModelError::bad(
                path,
                &key,
                format!("entry larger than the {} MiB accepted", MAX_ENTRY_BYTES >> 20),
            )
        };
        // The declared size can lie: the inflated stream is cut one byte past the limit too.
        if file.size() > MAX_ENTRY_BYTES {
            return Err(too_large());
        }
        let mut data = Vec::with_capacity(file.size() as usize);
        (&mut file)
            .take(MAX_ENTRY_BYTES + 1)
            .read_to_end(&mut data)
            .map_err(|e| ModelError::bad(path, &key, format!("cannot decompress: {e}")))?;
        if data.len() as u64 > MAX_ENTRY_BYTES {
            return Err(too_large());
        }
        total += data.len() as u64;
        if total > MAX_ARCHIVE_BYTES {
            return Err(format_err(format!(
                "the arrays decompress to more than the {} MiB accepted",
                MAX_ARCHIVE_BYTES >> 20
            )));
        }
        let array = parse_npy(&data).map_err(|source| ModelError::Npy {
            path: path.to_path_buf(),
            array: key.clone(),
            source,
        })?;
        arrays.insert(key, array);
    }
    Ok(arrays)
}

/// Array access with the checks every field needs.
struct Checker<'a> {
    arrays: &'a Arrays,
    path: &'a Path,
}

impl<'a> Checker<'a> {
    fn get(&self, name: &str) -> Result<&'a NpyArray, ModelError> {
        self.arrays.get(name).ok_or_else(|| ModelError::MissingArray {
            path: self.path.to_path_buf(),
            array: name.to_string(),
        })
    }

    fn bad(&self, name: &str, msg: impl Into<String>) -> ModelError {
        ModelError::bad(self.path, name, msg)
    }

    /// A finite float array of the given shape (`None` = any size on that axis).
    fn floats(&self, name: &str, shape: &[Option<usize>]) -> Result<(Vec<usize>, Vec<f64>), ModelError> {
        let a = self.get(name)?;
        let NpyData::Float(v) = &a.data else {
            return Err(self.bad(name, format!("dtype {} is not a float type", a.descr)));
        };
        self.check_shape(name, a, shape)?;
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(self.bad(name, format!("value {} at flat index {i} is not finite", v[i])));
        }
        Ok((a.shape.clone(), v.clone()))
    }

    /// An integer array of the given shape.
    fn ints(&self, name: &str, shape: &[Option<usize>]) -> Result<Vec<i64>, ModelError> {
        let a = self.get(name)?;
        let NpyData::Int(v) = &a.data else {
            return Err(self.bad(name, format!("dtype {} is not an integer type", a.descr)));
        };
        self.check_shape(name, a, shape)?;
        Ok(v.clone())
    }

    fn check_shape(&self, name: &str, a: &NpyArray, shape: &[Option<usize>]) -> Result<(), ModelError> {
        let ok =
            a.shape.len() == shape.len() && a.shape.iter().zip(shape).all(|(&d, s)| s.is_none_or(|s| s == d));
        if ok {
            Ok(())
        } else {
            let want: Vec<String> = shape
                .iter()
                .map(|s| s.map_or("*".to_string(), |d| d.to_string()))
                .collect();
            Err(self.bad(
                name,
                format!("shape {:?}, expected ({})", a.shape, want.join(", ")),
            ))
        }
    }
}

/// Builds and validates a model from named arrays (shared by the `.npz` and `.pkl` loaders).
pub(crate) fn model_from_arrays(arrays: &Arrays, path: &Path, side: Side) -> Result<HandModel, ModelError> {
    let c = Checker { arrays, path };
    let (shape, vt) = c.floats("v_template", &[None, Some(3)])?;
    let nv = shape[0];
    if nv == 0 {
        return Err(c.bad("v_template", "has no vertices"));
    }
    let v_template: Vec<[f64; 3]> = vt.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();

    let f = c.ints("f", &[None, Some(3)])?;
    if let Some(i) = f.iter().position(|&x| x < 0 || x >= nv as i64) {
        return Err(c.bad(
            "f",
            format!("index {} at flat position {i} is outside 0..{nv}", f[i]),
        ));
    }
    if f.is_empty() {
        return Err(c.bad("f", "has no faces"));
    }
    let faces: Vec<[u32; 3]> = f
        .chunks_exact(3)
        .map(|t| [t[0] as u32, t[1] as u32, t[2] as u32])
        .collect();

    let (sshape, sd) = c.floats("shapedirs", &[Some(nv), Some(3), None])?;
    let k = sshape[2];
    if k < NUM_BETAS {
        return Err(c.bad(
            "shapedirs",
            format!("has {k} components, expected at least {NUM_BETAS}"),
        ));
    }
    let shapedirs: Vec<f64> = sd
        .chunks_exact(k)
        .flat_map(|row| row[..NUM_BETAS].iter().copied())
        .collect();

    let pd = c.get("posedirs")?;
    let posedirs = if pd.shape.len() == 2 {
        // smplx layout: (135, V·3) → V×3×135.
        let (_, flat) = c.floats("posedirs", &[Some(NUM_POSE_FEATURES), Some(nv * 3)])?;
        let mut out = vec![0.0; nv * 3 * NUM_POSE_FEATURES];
        for p in 0..NUM_POSE_FEATURES {
            for i in 0..nv * 3 {
                out[i * NUM_POSE_FEATURES + p] = flat[p * nv * 3 + i];
            }
        }
        out
    } else {
        c.floats("posedirs", &[Some(nv), Some(3), Some(NUM_POSE_FEATURES)])?
            .1
    };

    let j_regressor = regressor(&c, nv)?;

    let (_, w) = c.floats("weights", &[Some(nv), Some(NUM_JOINTS)])?;
    let mut weights = Vec::with_capacity(nv);
    for (v, row) in w.chunks_exact(NUM_JOINTS).enumerate() {
        let sum: f64 = row.iter().sum();
        if (sum - 1.0).abs() > 1e-3 {
            return Err(c.bad("weights", format!("row {v} sums to {sum}, expected 1")));
        }
        let mut r = [0.0; NUM_JOINTS];
        r.copy_from_slice(row);
        weights.push(r);
    }

    let kt = c.ints("kintree_table", &[Some(2), Some(NUM_JOINTS)])?;
    let mut parents = [0i32; NUM_JOINTS];
    for j in 0..NUM_JOINTS {
        let p = kt[j];
        parents[j] = if j == 0 {
            if p >= 0 && p < NUM_JOINTS as i64 {
                return Err(c.bad("kintree_table", format!("root joint 0 has parent {p}")));
            }
            -1
        } else if p >= 0 && p < j as i64 {
            p as i32
        } else {
            return Err(c.bad(
                "kintree_table",
                format!("joint {j} has parent {p}: parents must come before their children"),
            ));
        };
        if kt[NUM_JOINTS + j] != j as i64 {
            return Err(c.bad(
                "kintree_table",
                format!("row 1 entry {j} is {}, expected joint id {j}", kt[NUM_JOINTS + j]),
            ));
        }
    }

    let (_, hands_components) = c.floats("hands_components", &[Some(NUM_HAND_POSE), Some(NUM_HAND_POSE)])?;
    let (_, hm) = c.floats("hands_mean", &[Some(NUM_HAND_POSE)])?;
    let mut hands_mean = [0.0; NUM_HAND_POSE];
    hands_mean.copy_from_slice(&hm);

    let tip_vertices = if arrays.contains_key("tip_vertices") {
        let t = c.ints("tip_vertices", &[Some(5)])?;
        if let Some(i) = t.iter().position(|&x| x < 0 || x >= nv as i64) {
            return Err(c.bad(
                "tip_vertices",
                format!("index {} at {i} is outside 0..{nv}", t[i]),
            ));
        }
        [0, 1, 2, 3, 4].map(|i| t[i] as u32)
    } else if nv == 778 {
        MANO_TIP_VERTICES
    } else {
        return Err(ModelError::MissingArray {
            path: path.to_path_buf(),
            array: format!("tip_vertices (required when V = {nv} ≠ 778)"),
        });
    };

    Ok(HandModel {
        side,
        v_template,
        faces,
        shapedirs,
        posedirs,
        j_regressor,
        weights,
        parents,
        hands_components,
        hands_mean,
        tip_vertices,
    })
}

/// The joint regressor from a dense or a sparse (CSR, CSC, COO) encoding.
fn regressor(c: &Checker, nv: usize) -> Result<Vec<Vec<(u32, f64)>>, ModelError> {
    let mut rows: Vec<BTreeMap<u32, f64>> = vec![BTreeMap::new(); NUM_JOINTS];
    let name;
    if c.arrays.contains_key("J_regressor") {
        name = "J_regressor";
        let (_, dense) = c.floats(name, &[Some(NUM_JOINTS), Some(nv)])?;
        for (j, row) in dense.chunks_exact(nv).enumerate() {
            for (v, &w) in row.iter().enumerate() {
                if w != 0.0 {
                    rows[j].insert(v as u32, w);
                }
            }
        }
    } else if c.arrays.contains_key("J_regressor_data") {
        name = "J_regressor_data";
        if c.arrays.contains_key("J_regressor_shape") {
            let s = c.ints("J_regressor_shape", &[Some(2)])?;
            if s != [NUM_JOINTS as i64, nv as i64] {
                return Err(c.bad("J_regressor_shape", format!("is {s:?}, expected [16, {nv}]")));
            }
        }
        let (_, data) = c.floats(name, &[None])?;
        let n = data.len();
        let mut put = |arr: &str, j: i64, v: i64, w: f64| -> Result<(), ModelError> {
            if j < 0 || j >= NUM_JOINTS as i64 || v < 0 || v >= nv as i64 {
                return Err(c.bad(arr, format!("entry ({j}, {v}) outside (16, {nv})")));
            }
            *rows[j as usize].entry(v as u32).or_insert(0.0) += w;
            Ok(())
        };
        if c.arrays.contains_key("J_regressor_indptr") {
            let indices = c.ints("J_regressor_indices", &[Some(n)])?;
            let indptr = c.ints("J_regressor_indptr", &[None])?;
            let csr = indptr.len() == NUM_JOINTS + 1;
            if !csr && indptr.len() != nv + 1 {
                return Err(c.bad(
                    "J_regressor_indptr",
                    format!(
                        "has {} entries, expected 17 (CSR) or {} (CSC)",
                        indptr.len(),
                        nv + 1
                    ),
                ));
            }
            for outer in 0..indptr.len() - 1 {
                let (a, b) = (indptr[outer], indptr[outer + 1]);
                if a < 0 || b < a || b > n as i64 {
                    return Err(c.bad("J_regressor_indptr", format!("bad range {a}..{b} at {outer}")));
                }
                for k in a as usize..b as usize {
                    let (j, v) = if csr {
                        (outer as i64, indices[k])
                    } else {
                        (indices[k], outer as i64)
                    };
                    put("J_regressor_indices", j, v, data[k])?;
                }
            }
        } else {
            let row = c.ints("J_regressor_row", &[Some(n)])?;
            let col = c.ints("J_regressor_col", &[Some(n)])?;
            for k in 0..n {
                put("J_regressor_row", row[k], col[k], data[k])?;
            }
        }
    } else {
        return Err(ModelError::MissingArray {
            path: c.path.to_path_buf(),
            array: "J_regressor (dense, or J_regressor_data + indices/indptr or row/col)".into(),
        });
    }
    let mut out = Vec::with_capacity(NUM_JOINTS);
    for (j, row) in rows.into_iter().enumerate() {
        let sum: f64 = row.values().sum();
        if (sum - 1.0).abs() > 1e-3 {
            return Err(c.bad(name, format!("row {j} sums to {sum}, expected 1")));
        }
        out.push(row.into_iter().filter(|&(_, w)| w != 0.0).collect());
    }
    Ok(out)
}

/// The name by which a user asks for the built-in hand where a model path is expected (`model`
/// parameters, `--model`); the empty name means it too.
pub const BUILTIN_MODEL: &str = "builtin";

/// Whether a model name asks for the built-in hand ([`BUILTIN_MODEL`] or empty).
pub fn is_builtin(model: &str) -> bool {
    model.is_empty() || model == BUILTIN_MODEL
}

/// Both hands of one model: the built-in hands (`None`), or a right-hand MANO-format `.npz` and its
/// mirror image as the left. One convention for every user of a model name, so that the synthetic
/// source, the tracker, the sinks and `sharpy eval` agree on a vertex's meaning.
pub fn load_hand_pair(right_npz: Option<&Path>) -> Result<PerSide<HandModel>, ModelError> {
    let Some(path) = right_npz else {
        return Ok(PerSide::from_fn(crate::builtin::builtin_hand));
    };
    let right = load_npz(path, Side::Right)?;
    Ok(PerSide::new(crate::builtin::mirror(right.clone()), right))
}
