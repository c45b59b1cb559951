//! The crate's one random stream, SplitMix64 (G. Steele, D. Lea, C. Flood, "Fast splittable
//! pseudorandom number generators", OOPSLA 2014; the seeder of the xoshiro generators): a
//! 64-bit state advanced by the golden gamma, each output a bijective mix of it. Small, fast
//! and deterministic; not for cryptography.
//!
//! Two ways to seed it, each kept bit for bit because results depend on them:
//! [`SplitMix64::stream`] (a Monte Carlo draw's stream, `uncertainty::interval`) and
//! [`SplitMix64::machine_stream`] (a catalogue machine's, `studies::catalogue`). Three unit
//! uniforms, for the same reason: [`SplitMix64::unit`] in `[0, 1)`,
//! [`SplitMix64::unit_nonzero`] in `(0, 1]` (Box-Muller takes its logarithm) and
//! [`SplitMix64::unit_centred`] strictly inside `(0, 1)`.

/// SplitMix64's state.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's finaliser (Stafford's Mix13): a bijection of u64 that mixes every bit.
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl SplitMix64 {
    /// The stream whose state starts at `seed` (the reference implementation's seeding).
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The stream of draw `index` of `seed`: its state is the mix of both, so streams of
    /// neighbouring indices are unrelated.
    pub fn stream(seed: u64, index: u64) -> Self {
        let mut s = SplitMix64::new(seed ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03));
        s.next_u64();
        s
    }

    /// The stream of machine `index` (1-based), draw `draw` (0 first) of catalogue `seed`:
    /// independent of the catalogue's size.
    pub fn machine_stream(seed: u64, index: u64, draw: u64) -> Self {
        let base = SplitMix64::new(seed).next_u64();
        SplitMix64::new(mix64(
            base ^ mix64(index.wrapping_mul(GOLDEN_GAMMA) ^ mix64(draw.wrapping_add(1))),
        ))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        mix64(self.state)
    }

    /// Uniform in [0, 1), 53 bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in (0, 1]: 53 random bits, never 0 (Box-Muller takes its logarithm).
    pub fn unit_nonzero(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 / (1u64 << 53) as f64
    }

    /// Uniform strictly inside (0, 1): the midpoints of the 2^53 cells.
    pub fn unit_centred(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform over 0..n (n >= 1; Lemire's multiply-shift, bias below 2^-50 for small n).
    pub fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }

    /// One of `items` (not empty), uniformly.
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }

    /// Two independent standard normals (Box-Muller).
    pub fn normal_pair(&mut self) -> (f64, f64) {
        let r = (-2.0 * self.unit_nonzero().ln()).sqrt();
        let a = std::f64::consts::TAU * self.unit_nonzero();
        (r * a.cos(), r * a.sin())
    }

    /// `n` standard normals.
    pub fn normals(&mut self, n: usize) -> Vec<f64> {
        let mut out = Vec::with_capacity(n + 1);
        while out.len() < n {
            let (a, b) = self.normal_pair();
            out.push(a);
            out.push(b);
        }
        out.truncate(n);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_matches_the_reference_sequence() {
        // The first outputs for seed 0 of the reference implementation (Vigna's
        // splitmix64.c; also Java's SplittableRandom).
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(r.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn draws_stay_in_their_ranges() {
        let mut r = SplitMix64::new(7);
        for _ in 0..10_000 {
            let u = r.unit();
            assert!((0.0..1.0).contains(&u));
            assert!(r.below(3) < 3);
        }
    }
}
