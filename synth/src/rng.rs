//! The synthetic source's random numbers: sharpy's seeded xoshiro256++ ([`sharpy_rng`]) and a
//! table-based Gaussian for per-pixel noise: the same seed gives the same frames everywhere.
//!
//! A generator per frame (and per purpose) is derived from the seed with [`Rng::stream`], so a
//! frame's noise does not depend on which frames were rendered before it.

/// The synthetic world's generator (xoshiro256++; one stream per seed, purpose and index).
pub use sharpy_rng::Xoshiro256pp as Rng;

/// A standard normal sampled by table look-up: 4 samples from one 64-bit draw. Used for the
/// per-pixel depth and colour noise, where Box–Muller would cost more than the rendering.
#[derive(Clone, Debug)]
pub struct GaussTable {
    table: Vec<f32>,
}

/// Entries of the inverse-CDF table (16 bits of randomness per sample).
const TABLE_SIZE: usize = 1 << 16;

impl Default for GaussTable {
    fn default() -> Self {
        Self::new()
    }
}

impl GaussTable {
    /// Builds the table: entry i is Φ⁻¹((i + 0.5)/N), so samples have mean 0 and standard
    /// deviation 1 (to 0.1 %), tails cut at about 4.3 σ.
    pub fn new() -> Self {
        let mut table: Vec<f32> = (0..TABLE_SIZE)
            .map(|i| inverse_normal_cdf((i as f64 + 0.5) / TABLE_SIZE as f64) as f32)
            .collect();
        // Renormalise so the discrete distribution has unit variance exactly.
        let var = table.iter().map(|&x| (x as f64) * (x as f64)).sum::<f64>() / TABLE_SIZE as f64;
        let k = (1.0 / var.sqrt()) as f32;
        for x in &mut table {
            *x *= k;
        }
        GaussTable { table }
    }

    /// The sample for 16 random bits (the low 16 bits of `bits`).
    #[inline]
    pub fn at(&self, bits: u32) -> f32 {
        self.table[(bits & 0xFFFF) as usize]
    }

    /// Four standard normal samples from one draw of `rng`.
    #[inline]
    pub fn four(&self, rng: &mut Rng) -> [f32; 4] {
        let r = rng.next_u64();
        let at = |k: u32| self.table[((r >> (16 * k)) & 0xFFFF) as usize];
        [at(0), at(1), at(2), at(3)]
    }
}

/// Φ⁻¹(p) by Acklam's rational approximation refined with one Halley step (|error| < 1e-12).
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let x = if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    // One Halley refinement step with the complementary error function.
    let e = 0.5 * erfc(-x / std::f64::consts::SQRT_2) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (x * x / 2.0).exp();
    x - u / (1.0 + x * u / 2.0)
}

/// erfc(x) (Numerical Recipes' Chebyshev fit, relative error < 1.2e-7): enough for one Halley step.
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_standard_normal() {
        let g = GaussTable::new();
        let mut rng = Rng::new(3);
        let (mut s, mut s2, n) = (0.0f64, 0.0f64, 200_000);
        for _ in 0..n / 4 {
            for x in g.four(&mut rng) {
                s += x as f64;
                s2 += (x as f64) * (x as f64);
            }
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
    }
}
