//! Closest-point correspondences for the fit's later stage: each observed point is paired again
//! with the nearest posed model vertex that faces the camera (ICP), for frames whose predicted F
//! cannot be trusted.
//!
//! The predicted correspondences place each pixel on the hand; where a detector trained on
//! synthetic images sees real skin, they place it on the wrong part, and E3d then holds the
//! surface off the measured one. Re-pairing by position keeps what the depth says (where the
//! surface is) and leaves where each part of the hand goes to the other terms (the 2D landmarks).

use crate::matching::Tree;
use kiddo::SquaredEuclidean;
use sharpy_core::vec3::dot;
use sharpy_messages::Match3d;

/// `matches` with each vertex replaced by the nearest camera-facing vertex of the posed model
/// (`vertices`, `normals`: camera frame, metres); unchanged when no vertex faces the camera.
pub fn closest_front_vertices(
    matches: &[Match3d],
    vertices: &[[f64; 3]],
    normals: &[[f64; 3]],
) -> Vec<Match3d> {
    // A vertex faces the camera (at the origin, looking along +z) when its normal points back
    // along the ray to it.
    let (mut pts, mut ids) = (Vec::new(), Vec::new());
    for (i, (v, n)) in vertices.iter().zip(normals).enumerate() {
        // A non-finite pose (the solver's problem to report) must not reach the tree.
        if dot(*v, *n) < 0.0 && v.iter().all(|x| x.is_finite()) {
            pts.push([v[0] as f32, v[1] as f32, v[2] as f32]);
            ids.push(i as u32);
        }
    }
    if pts.is_empty() {
        return matches.to_vec();
    }
    let tree = Tree::new_from_slice(&pts);
    matches
        .iter()
        .map(|m| {
            let nn = tree.nearest_one::<SquaredEuclidean>(&m.point);
            Match3d {
                vertex: ids[nn.item as usize],
                ..*m
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point_at(p: [f32; 3], vertex: u32) -> Match3d {
        Match3d {
            pixel: [0, 0],
            point: p,
            normal: [0.0, 0.0, -1.0],
            vertex,
            label: 0,
            distance: 0.0,
        }
    }

    #[test]
    fn pairs_each_point_with_the_nearest_vertex_facing_the_camera() {
        // Two vertices in front of the camera facing it, and one just behind the first facing away
        // (the far side of a thin hand): it is the nearest to the first point but never chosen.
        let vertices = [[0.0, 0.0, 0.5], [0.05, 0.0, 0.5], [0.0, 0.0, 0.501]];
        let normals = [[0.0, 0.0, -1.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]];
        let matches = [point_at([0.0, 0.0, 0.5012], 1), point_at([0.049, 0.0, 0.5], 0)];
        let paired = closest_front_vertices(&matches, &vertices, &normals);
        assert_eq!(paired.iter().map(|m| m.vertex).collect::<Vec<_>>(), [0, 1]);
        // Everything else about a match stays as the match stage made it.
        assert_eq!(paired[0].point, matches[0].point);
        assert_eq!(paired[1].normal, matches[1].normal);
    }

    #[test]
    fn without_a_vertex_facing_the_camera_the_matches_stay() {
        let vertices = [[0.0, 0.0, 0.5]];
        let normals = [[0.0, 0.0, 1.0]];
        let matches = [point_at([0.0, 0.0, 0.5], 7)];
        assert_eq!(closest_front_vertices(&matches, &vertices, &normals), matches);
    }
}
