//! sharpy's one home for seeded random numbers: the synthetic world, the corrupted oracle, the
//! built-in pose corpus and the tests all draw from these two generators.
//!
//! Seeds define data (the training sets and the benchmarks are named by their seeds), so a stream
//! must never change: every generator here is specified bit for bit, has no platform-dependent
//! part, and each conversion to floats or integers is named by what it does. Where two users
//! convert differently (an old choice that data already depends on), both conversions live here,
//! side by side, with the reason.

#![warn(missing_docs)]

/// One step of splitmix64 (Steele, Lea and Flood 2014): advances `state` by the golden-ratio
/// increment and returns the mixed value. A good 64-bit mixer, used on its own and to seed and
/// derive the other generator's streams.
#[inline]
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// 53 random bits as a uniform f64 in [0, 1).
#[inline]
pub fn unit_f64(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// 24 random bits as a uniform f32 in [0, 1).
#[inline]
pub fn unit_f32(bits: u64) -> f32 {
    (bits >> 40) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// The uniform draws both generators offer, from their `next_u64`: one definition for both.
macro_rules! uniform_draws {
    ($t:ty) => {
        impl $t {
            /// Uniform in [0, 1) (53 bits).
            #[inline]
            pub fn uniform(&mut self) -> f64 {
                unit_f64(self.next_u64())
            }

            /// Uniform in [lo, hi).
            #[inline]
            pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
                lo + (hi - lo) * self.uniform()
            }

            /// Uniform in [0, 1) as f32 (24 bits).
            #[inline]
            pub fn uniform_f32(&mut self) -> f32 {
                unit_f32(self.next_u64())
            }
        }
    };
}

uniform_draws!(SplitMix64);
uniform_draws!(Xoshiro256pp);

/// splitmix64 as a generator: one u64 of state. Small and fast; the corrupted oracle, the pose
/// corpus and the tests use it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        splitmix64(&mut self.0)
    }

    /// A standard normal sample (Box–Muller, u₁ clamped away from 0).
    pub fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// A standard normal sample in f32 arithmetic (Box–Muller on 24-bit uniforms, u₁ ≥ 1e-7): the
    /// oracle's corruption noise.
    pub fn normal_f32(&mut self) -> f32 {
        let u1 = self.uniform_f32().max(1e-7);
        let u2 = self.uniform_f32();
        (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
    }

    /// An index below `n` from the high 32 bits by multiply–shift (`n` < 2³²; 0 gives 0). Its bias
    /// is below n / 2³², far under anything a test or a corruption could see.
    #[inline]
    pub fn index(&mut self, n: usize) -> usize {
        ((self.next_u64() >> 32) as usize * n) >> 32
    }
}

/// xoshiro256++ (Blackman and Vigna 2019) seeded by splitmix64: fast, 256 bits of state, good
/// statistical quality. The synthetic world's generator, with one stream per (seed, purpose,
/// index) so that a frame's randomness does not depend on which frames were drawn before it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Xoshiro256pp {
    s: [u64; 4],
}

impl Xoshiro256pp {
    /// A generator from a 64-bit seed (expanded with splitmix64, so any seed is fine).
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let s = [
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
            splitmix64(&mut sm),
        ];
        Xoshiro256pp { s }
    }

    /// An independent generator for (`seed`, `purpose`, `index`), e.g. the depth noise of frame 7.
    pub fn stream(seed: u64, purpose: u64, index: u64) -> Self {
        let mut sm = seed ^ purpose.wrapping_mul(0xA076_1D64_78BD_642F);
        let a = splitmix64(&mut sm);
        let mut sm2 = a ^ index.wrapping_mul(0xE703_7ED1_A0B4_28DB);
        Xoshiro256pp::new(splitmix64(&mut sm2))
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A standard normal sample (Box–Muller with u₁ = 1 − uniform ∈ (0, 1]).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// An integer below `n` as the remainder of 64 bits (`n` > 0; 0 gives 0). Its bias is below
    /// n / 2⁶⁴ (5·10⁻¹⁹ for the scene's choices among a handful): kept as it is because the
    /// synthetic data of every seed depends on it.
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 { 0 } else { self.next_u64() % n }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first two outputs of `Xoshiro256pp::new(0)` and of `stream(7, 2, 3)`.
    const PINNED_NEW_0: [u64; 2] = [5987356902031041503, 7051070477665621255];
    const PINNED_STREAM_7_2_3: [u64; 2] = [2429049012760114268, 14465088463725604549];

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // The first outputs for seed 1234567 (Vigna's splitmix64.c).
        let mut s = SplitMix64(1234567);
        let got: Vec<u64> = (0..3).map(|_| s.next_u64()).collect();
        assert_eq!(
            got,
            [6457827717110365317, 3203168211198807973, 9817491932198370423]
        );
    }

    #[test]
    fn xoshiro256pp_matches_the_reference_sequence() {
        // The first outputs from the state (1, 2, 3, 4) (Blackman and Vigna's
        // xoshiro256plusplus.c, as rand_xoshiro's tests publish them).
        let mut x = Xoshiro256pp { s: [1, 2, 3, 4] };
        let got: Vec<u64> = (0..10).map(|_| x.next_u64()).collect();
        assert_eq!(
            got,
            [
                41943041,
                58720359,
                3588806011781223,
                3591011842654386,
                9228616714210784205,
                9973669472204895162,
                14011001112246962877,
                12406186145184390807,
                15849039046786891736,
                10450023813501588000
            ]
        );
    }

    #[test]
    fn seeds_and_streams_never_change() {
        // Every synthetic frame of every seed hangs on these: pinned as this crate first drew them.
        let mut x = Xoshiro256pp::new(0);
        assert_eq!([x.next_u64(), x.next_u64()], PINNED_NEW_0);
        let mut x = Xoshiro256pp::stream(7, 2, 3);
        assert_eq!([x.next_u64(), x.next_u64()], PINNED_STREAM_7_2_3);
    }

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| Xoshiro256pp::stream(1, 2, 3).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(
            Xoshiro256pp::stream(1, 2, 3).next_u64(),
            Xoshiro256pp::stream(1, 2, 4).next_u64()
        );
    }

    #[test]
    fn conversions_stay_in_their_ranges() {
        let mut r = SplitMix64(7);
        for _ in 0..10_000 {
            let (u, f, i) = (r.uniform(), r.uniform_f32(), r.index(5));
            assert!((0.0..1.0).contains(&u) && (0.0..1.0).contains(&f) && i < 5);
        }
        let mut x = Xoshiro256pp::new(7);
        assert!((0..10_000).all(|_| x.below(3) < 3 && (2.0..3.0).contains(&x.range(2.0, 3.0))));
    }
}
