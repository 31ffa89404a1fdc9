//! The depth sensor model of the synthetic source: turns the ideal rendered depth into what a
//! consumer RGB-D camera delivers — axial noise growing as z², mm quantisation, missing pixels at
//! silhouette edges and at grazing angles, random dropout and flying pixels at discontinuities.
//!
//! Why each effect: the tracker's filters (t_d, t_n, t_3d) and the uncertainty stage exist for
//! exactly these artefacts, so the benchmark must contain them.

use crate::rng::{GaussTable, Rng};
use sharpy_geometry::Image;

/// Parameters of the sensor model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthNoise {
    /// Axial noise σ at the reference distance (m); σ(z) = `sigma_ref`·(z / `z_ref`)².
    pub sigma_ref: f32,
    /// Reference distance of `sigma_ref` (m).
    pub z_ref: f32,
    /// Probability that a pixel is missing anywhere (random dropout).
    pub dropout: f32,
    /// Probability that a pixel on a depth discontinuity is missing.
    pub edge_missing: f32,
    /// Probability that a pixel on a depth discontinuity is a flying pixel (a mix of the two
    /// depths across the edge).
    pub edge_flying: f32,
    /// Below this |cos| between normal and viewing ray, pixels go missing (grazing surfaces).
    pub grazing_cos: f32,
    /// Nearest and farthest measurable depth (m).
    pub range: (f32, f32),
}

impl Default for DepthNoise {
    fn default() -> Self {
        DepthNoise {
            sigma_ref: 0.0015,
            z_ref: 0.5,
            dropout: 0.005,
            edge_missing: 0.4,
            edge_flying: 0.25,
            grazing_cos: 0.12,
            range: (0.15, 6.0),
        }
    }
}

impl DepthNoise {
    /// The noise σ (m) at depth z (m).
    pub fn sigma(&self, z: f32) -> f32 {
        let r = z / self.z_ref;
        self.sigma_ref * r * r
    }
}

/// The depth jump (m) above which two neighbouring pixels are on different surfaces.
fn is_jump(a: f32, b: f32) -> bool {
    (a - b).abs() > 0.01f32.max(0.03 * a.min(b))
}

/// Ideal depth (m) to sensor depth (mm). With `model = None` the depth is only quantised.
/// `facing` is |cos| between surface normal and viewing ray per pixel (same size as `depth`).
pub fn sensor_depth(
    depth: &Image<f32>,
    facing: &Image<f32>,
    model: Option<&DepthNoise>,
    gauss: &GaussTable,
    rng: &mut Rng,
) -> Image<u16> {
    let (w, h) = depth.size();
    let quantise = |z: f32, range: (f32, f32)| -> u16 {
        if !(z >= range.0 && z <= range.1) {
            return 0;
        }
        sharpy_geometry::depth::metres_to_mm(z)
    };
    let Some(m) = model else {
        return depth.map(|&z| quantise(z, (0.001, 65.0)));
    };
    let d = depth.data();
    let f = facing.data();
    let (wu, hu) = (w as usize, h as usize);
    let mut out = vec![0u16; d.len()];
    // One 64-bit draw serves two pixels: 16 bits of uniform and 16 bits of Gaussian each.
    let mut bits = 0u64;
    let mut left = 0u32;
    let mut draw16 = |rng: &mut Rng| -> u32 {
        if left == 0 {
            bits = rng.next_u64();
            left = 4;
        }
        left -= 1;
        let v = (bits & 0xFFFF) as u32;
        bits >>= 16;
        v
    };
    let unit = |v: u32| v as f32 * (1.0 / 65_536.0);
    for y in 0..hu {
        for x in 0..wu {
            let i = y * wu + x;
            let z = d[i];
            if z <= 0.0 {
                continue;
            }
            // The neighbour across the largest jump, if any (4-neighbourhood).
            let mut other = 0.0f32;
            let mut jump = 0.0f32;
            for (ok, j) in [
                (x > 0, i.wrapping_sub(1)),
                (x + 1 < wu, i + 1),
                (y > 0, i.wrapping_sub(wu)),
                (y + 1 < hu, i + wu),
            ] {
                if ok {
                    let zn = d[j];
                    if zn > 0.0 && is_jump(z, zn) && (zn - z).abs() > jump {
                        jump = (zn - z).abs();
                        other = zn;
                    }
                }
            }
            let r = unit(draw16(rng));
            let mut z = z;
            if jump > 0.0 {
                if r < m.edge_missing {
                    continue;
                }
                if r < m.edge_missing + m.edge_flying {
                    let a = 0.15 + 0.7 * unit(draw16(rng));
                    z += a * (other - z);
                }
            } else if r < m.dropout {
                continue;
            }
            if f.get(i).is_some_and(|&c| c < m.grazing_cos) {
                continue;
            }
            z += m.sigma(z) * gauss.at(draw16(rng));
            out[i] = quantise(z, m.range);
        }
    }
    Image::from_vec(w, h, out).unwrap_or_else(|_| Image::new(w, h, 0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_wall_noise_matches_sigma() {
        let g = GaussTable::new();
        let m = DepthNoise::default();
        for z in [0.5f32, 1.0] {
            let depth = Image::new(200, 200, z);
            let facing = Image::new(200, 200, 1.0);
            let mut rng = Rng::new(1);
            let out = sensor_depth(&depth, &facing, Some(&m), &g, &mut rng);
            let vals: Vec<f64> = out
                .data()
                .iter()
                .filter(|&&v| v > 0)
                .map(|&v| f64::from(v) * sharpy_geometry::depth::METRES_PER_MM)
                .collect();
            let mean = vals.iter().sum::<f64>() / vals.len() as f64;
            let sd = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / vals.len() as f64).sqrt();
            let expect = m.sigma(z) as f64;
            // Quantisation adds (1 mm)²/12 of variance.
            let expect = (expect * expect + 1e-6 / 12.0).sqrt();
            assert!((sd / expect - 1.0).abs() < 0.08, "z {z}: sd {sd} vs {expect}");
        }
    }
}
