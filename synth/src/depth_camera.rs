//! A second, depth-only camera beside the colour camera, as an RGB-D camera with two sensors has
//! one: the scene of a frame rendered again from that camera's pose and intrinsics, in its units.
//! It makes recordings whose depth is not registered to colour, with the truth known.

use crate::render::{PosedHand, Prop, ball_mesh};
use crate::scene::{SceneStyle, background_mesh};
use sharpy_geometry::{GeometryError, Image, Intrinsics, RasterOptions, Rasterizer, TriMesh};
use sharpy_io::RigCalibration;

/// What a frame's scene is made of, colour-camera frame: what a second camera renders again.
pub struct SceneView<'a> {
    /// The posed hands (with their balls and forearms).
    pub hands: &'a [PosedHand<'a>],
    /// Held objects.
    pub props: &'a [Prop],
    /// The wall, table and clutter.
    pub style: &'a SceneStyle,
    /// The colour camera.
    pub color: &'a Intrinsics,
}

/// The ideal depth `rig`'s depth camera measures of `scene`, in its units (`rig.depth_unit_m`;
/// 0 = nothing, or beyond what 16 bits hold).
pub fn render_depth_camera(scene: &SceneView<'_>, rig: &RigCalibration) -> Result<Image<u16>, GeometryError> {
    let mut mesh = TriMesh::default();
    for h in scene.hands {
        mesh.append(&TriMesh {
            vertices: h.vertices.clone(),
            triangles: h.asset.model.faces.clone(),
        });
        if let Some((c, r)) = h.ball {
            mesh.append(&ball_mesh(c, r));
        }
        if let Some(f) = &h.forearm {
            mesh.append(f);
        }
    }
    for p in scene.props {
        mesh.append(&p.mesh);
    }
    // The wall is sized to fill the wider of the two views.
    let wider = if rig.depth.width as f64 / rig.depth.fx > scene.color.width as f64 / scene.color.fx {
        &rig.depth
    } else {
        scene.color
    };
    mesh.append(&background_mesh(scene.style, wider).0);
    let color_to_depth = rig.depth_to_color.inverse();
    for v in &mut mesh.vertices {
        *v = color_to_depth.apply(v.map(f64::from)).map(|c| c as f32);
    }
    let mut raster = Rasterizer::new(RasterOptions::default());
    let vis = raster.render(&mesh.vertices, &mesh.triangles, &rig.depth)?;
    let per_metre = 1.0 / rig.depth_unit_m;
    Ok(vis.depth().map(|&z| {
        let units = (f64::from(z) * per_metre).round();
        if z > 0.0 && units < f64::from(u16::MAX) {
            units as u16
        } else {
            0
        }
    }))
}
