//! Mesh export for people and other tools: Wavefront OBJ and ASCII PLY with optional per-vertex
//! colours; errors name the path.

use crate::error::ModelError;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Writes a triangle mesh as Wavefront OBJ (1-based indices, counter-clockwise faces).
pub fn write_obj(
    path: impl AsRef<Path>,
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
) -> Result<(), ModelError> {
    let path = path.as_ref();
    let mut out = Vec::new();
    obj_to(&mut out, vertices, faces);
    std::fs::write(path, out).map_err(|e| ModelError::io(path, e))
}

/// The OBJ text of a mesh (see [`write_obj`]).
pub fn obj_string(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> String {
    let mut out = Vec::new();
    obj_to(&mut out, vertices, faces);
    String::from_utf8_lossy(&out).into_owned()
}

fn obj_to(out: &mut Vec<u8>, vertices: &[[f64; 3]], faces: &[[u32; 3]]) {
    let mut w = BufWriter::new(out);
    // Writing into a Vec cannot fail; ignore the infallible results.
    let _ = writeln!(
        w,
        "# sharpy hand mesh: {} vertices, {} faces",
        vertices.len(),
        faces.len()
    );
    for v in vertices {
        let _ = writeln!(w, "v {} {} {}", v[0], v[1], v[2]);
    }
    for f in faces {
        let _ = writeln!(w, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    let _ = w.flush();
}

/// Writes a triangle mesh as ASCII PLY, with `red green blue` per vertex when `colors` is given.
///
/// `colors`, when present, must have one entry per vertex.
pub fn write_ply(
    path: impl AsRef<Path>,
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    colors: Option<&[[u8; 3]]>,
) -> Result<(), ModelError> {
    let path = path.as_ref();
    if let Some(c) = colors
        && c.len() != vertices.len()
    {
        return Err(ModelError::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("{} colours for {} vertices", c.len(), vertices.len()),
            ),
        ));
    }
    let mut out = Vec::new();
    {
        let mut w = BufWriter::new(&mut out);
        let _ = writeln!(w, "ply\nformat ascii 1.0\ncomment sharpy hand mesh");
        let _ = writeln!(w, "element vertex {}", vertices.len());
        let _ = writeln!(w, "property float x\nproperty float y\nproperty float z");
        if colors.is_some() {
            let _ = writeln!(w, "property uchar red\nproperty uchar green\nproperty uchar blue");
        }
        let _ = writeln!(w, "element face {}", faces.len());
        let _ = writeln!(w, "property list uchar int vertex_indices\nend_header");
        for (i, v) in vertices.iter().enumerate() {
            match colors {
                Some(c) => {
                    let _ = writeln!(
                        w,
                        "{} {} {} {} {} {}",
                        v[0], v[1], v[2], c[i][0], c[i][1], c[i][2]
                    );
                }
                None => {
                    let _ = writeln!(w, "{} {} {}", v[0], v[1], v[2]);
                }
            }
        }
        for f in faces {
            let _ = writeln!(w, "3 {} {} {}", f[0], f[1], f[2]);
        }
        let _ = w.flush();
    }
    std::fs::write(path, out).map_err(|e| ModelError::io(path, e))
}
