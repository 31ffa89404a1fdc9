//! Catmull–Clark subdivision of the control cage as sparse linear stencils, plus the limit-point
//! projection: the built-in hand's surface is `limit · subdivide · cage`, one fixed topology.

use std::collections::HashMap;

/// A sparse linear map from old vertices to new ones: row `i` lists `(old vertex, weight)`.
pub(crate) type Stencil = Vec<Vec<(u32, f64)>>;

/// Result of one Catmull–Clark step on a closed polygon mesh.
pub(crate) struct Subdivided {
    /// New vertex `i` as a combination of the old vertices.
    pub stencil: Stencil,
    /// The new faces, all quads, winding as the parent face.
    pub quads: Vec<[u32; 4]>,
    /// Index of the face point of each old face (a new vertex).
    pub face_point: Vec<u32>,
}

/// One Catmull–Clark step (Catmull & Clark 1978; closed meshes only, no creases).
///
/// New vertices are ordered: old vertices' points (V), edge points (E, in first-seen order),
/// face points (F). `faces` must be a closed oriented 2-manifold (every edge in two faces).
pub(crate) fn catmull_clark(num_vertices: usize, faces: &[Vec<u32>]) -> Subdivided {
    // Edge table: undirected edge -> index; adjacency counts for valence.
    let mut edge_index: HashMap<(u32, u32), u32> = HashMap::new();
    let mut edges: Vec<(u32, u32)> = Vec::new();
    let mut edge_faces: Vec<Vec<u32>> = Vec::new();
    for (fi, f) in faces.iter().enumerate() {
        for i in 0..f.len() {
            let (a, b) = (f[i], f[(i + 1) % f.len()]);
            let key = (a.min(b), a.max(b));
            let e = *edge_index.entry(key).or_insert_with(|| {
                edges.push(key);
                edge_faces.push(Vec::new());
                (edges.len() - 1) as u32
            });
            edge_faces[e as usize].push(fi as u32);
        }
    }
    let nv = num_vertices;
    let ne = edges.len();
    let nf = faces.len();
    // Face points: centroid of the face.
    let face_rows: Vec<Vec<(u32, f64)>> = faces
        .iter()
        .map(|f| f.iter().map(|&v| (v, 1.0 / f.len() as f64)).collect())
        .collect();
    let mut stencil: Stencil = vec![Vec::new(); nv + ne + nf];
    // Edge points: average of the two ends and the two adjacent face points.
    for (e, &(a, b)) in edges.iter().enumerate() {
        let mut row = vec![(a, 0.25), (b, 0.25)];
        for &fi in &edge_faces[e] {
            for &(v, w) in &face_rows[fi as usize] {
                row.push((v, 0.25 * w));
            }
        }
        stencil[nv + e] = merge(row);
    }
    // Vertex points: (F + 2R + (n − 3)P) / n with F the mean of adjacent face points and R the
    // mean of adjacent edge midpoints.
    let mut vert_faces: Vec<Vec<u32>> = vec![Vec::new(); nv];
    for (fi, f) in faces.iter().enumerate() {
        for &v in f {
            vert_faces[v as usize].push(fi as u32);
        }
    }
    let mut vert_edges: Vec<Vec<u32>> = vec![Vec::new(); nv];
    for (e, &(a, b)) in edges.iter().enumerate() {
        vert_edges[a as usize].push(e as u32);
        vert_edges[b as usize].push(e as u32);
    }
    for v in 0..nv {
        let n = vert_edges[v].len() as f64;
        if n == 0.0 {
            stencil[v] = vec![(v as u32, 1.0)];
            continue;
        }
        let mut row = vec![(v as u32, (n - 3.0) / n)];
        let nfaces = vert_faces[v].len() as f64;
        for &fi in &vert_faces[v] {
            for &(u, w) in &face_rows[fi as usize] {
                row.push((u, w / (nfaces * n)));
            }
        }
        for &e in &vert_edges[v] {
            let (a, b) = edges[e as usize];
            // 2R/n with R the mean of the edge midpoints.
            row.push((a, 1.0 / (n * n)));
            row.push((b, 1.0 / (n * n)));
        }
        stencil[v] = merge(row);
    }
    for (fi, row) in face_rows.into_iter().enumerate() {
        stencil[nv + ne + fi] = row;
    }
    // Sub-quads: (vertex, edge to next, face, edge from previous), keeps the winding.
    let mut quads = Vec::new();
    for (fi, f) in faces.iter().enumerate() {
        let n = f.len();
        let fp = (nv + ne + fi) as u32;
        for i in 0..n {
            let prev = f[(i + n - 1) % n];
            let cur = f[i];
            let next = f[(i + 1) % n];
            let e_next = edge_index[&(cur.min(next), cur.max(next))];
            let e_prev = edge_index[&(cur.min(prev), cur.max(prev))];
            quads.push([cur, nv as u32 + e_next, fp, nv as u32 + e_prev]);
        }
    }
    let face_point = (0..nf).map(|fi| (nv + ne + fi) as u32).collect();
    Subdivided {
        stencil,
        quads,
        face_point,
    }
}

/// Limit-point stencil of a closed all-quad Catmull–Clark mesh: each vertex moves to its
/// position on the limit surface, `(n²·v + 4·Σ e_j + Σ f_j) / (n·(n + 5))` (Halstead et al. 1993),
/// with `e_j` the edge neighbours and `f_j` the opposite corners of the adjacent quads.
pub(crate) fn limit_stencil(num_vertices: usize, quads: &[[u32; 4]]) -> Stencil {
    let mut edge_nb: Vec<Vec<u32>> = vec![Vec::new(); num_vertices];
    let mut diag_nb: Vec<Vec<u32>> = vec![Vec::new(); num_vertices];
    for q in quads {
        for i in 0..4 {
            let v = q[i] as usize;
            // Each edge is seen once from each of its two quads: keep the "next" neighbour only,
            // which visits every edge neighbour of a closed-mesh vertex exactly once.
            edge_nb[v].push(q[(i + 1) % 4]);
            diag_nb[v].push(q[(i + 2) % 4]);
        }
    }
    (0..num_vertices)
        .map(|v| {
            let n = edge_nb[v].len() as f64;
            if n == 0.0 {
                return vec![(v as u32, 1.0)];
            }
            let denom = n * (n + 5.0);
            let mut row = vec![(v as u32, n * n / denom)];
            row.extend(edge_nb[v].iter().map(|&u| (u, 4.0 / denom)));
            row.extend(diag_nb[v].iter().map(|&u| (u, 1.0 / denom)));
            merge(row)
        })
        .collect()
}

/// Composition `outer ∘ inner`: rows of `outer` index rows of `inner`.
pub(crate) fn compose(outer: &Stencil, inner: &Stencil) -> Stencil {
    outer
        .iter()
        .map(|row| {
            let mut acc = Vec::new();
            for &(i, w) in row {
                acc.extend(inner[i as usize].iter().map(|&(j, x)| (j, w * x)));
            }
            merge(acc)
        })
        .collect()
}

/// Applies a stencil to per-vertex data of any fixed width.
pub(crate) fn apply<const N: usize>(stencil: &Stencil, data: &[[f64; N]]) -> Vec<[f64; N]> {
    stencil
        .iter()
        .map(|row| {
            let mut out = [0.0; N];
            for &(i, w) in row {
                let d = &data[i as usize];
                for k in 0..N {
                    out[k] += w * d[k];
                }
            }
            out
        })
        .collect()
}

/// Sums duplicate entries of a sparse row and sorts it by vertex (deterministic order).
fn merge(mut row: Vec<(u32, f64)>) -> Vec<(u32, f64)> {
    row.sort_by_key(|&(i, _)| i);
    let mut out: Vec<(u32, f64)> = Vec::with_capacity(row.len());
    for (i, w) in row {
        match out.last_mut() {
            Some(last) if last.0 == i => last.1 += w,
            _ => out.push((i, w)),
        }
    }
    out
}
