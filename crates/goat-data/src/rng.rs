//! A small deterministic random number generator (SplitMix64) and seed derivation.
//!
//! Outputs must be byte-identical for the same seed at any thread count, so randomness never
//! comes from a shared stream: each unit of work derives its own seed from the run seed and a
//! stable key ([`derive_seed`]).

/// SplitMix64: tiny, fast, and statistically good enough for procedural content.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator started at `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.0)
    }

    /// A uniform float in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform float in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// A uniform integer in `[lo, hi]`.
    pub fn int(&mut self, lo: i64, hi: i64) -> i64 {
        debug_assert!(lo <= hi);
        lo + (self.next_u64() % ((hi - lo) as u64 + 1)) as i64
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

/// The SplitMix64 finaliser: a bijective 64-bit hash.
pub fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// `n` values `f(s)` of the states `s` that [`mix`] steps through from `seed`: the test data a
/// proptest case draws from its seed.
#[cfg(test)]
pub(crate) fn test_values<T>(seed: u64, n: usize, f: impl FnMut(u64) -> T) -> Vec<T> {
    let mut s = seed;
    std::iter::repeat_with(|| {
        s = mix(s);
        s
    })
    .take(n)
    .map(f)
    .collect()
}

/// A seed for one unit of work, from the run seed and a stable key (e.g. a sample key or index).
pub fn derive_seed(run_seed: u64, key: &str) -> u64 {
    // FNV-1a over the key, then mixed with the run seed.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in key.as_bytes() {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    mix(run_seed ^ mix(h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_key_sensitive() {
        let a: Vec<u64> = (0..4)
            .map({
                let mut r = Rng::new(7);
                move |_| r.next_u64()
            })
            .collect();
        let b: Vec<u64> = (0..4)
            .map({
                let mut r = Rng::new(7);
                move |_| r.next_u64()
            })
            .collect();
        assert_eq!(a, b);
        assert_ne!(derive_seed(1, "scene-0"), derive_seed(1, "scene-1"));
        assert_ne!(derive_seed(1, "scene-0"), derive_seed(2, "scene-0"));
        let mut r = Rng::new(3);
        for _ in 0..1000 {
            let v = r.range(-2.0, 5.0);
            assert!((-2.0..5.0).contains(&v));
            let i = r.int(3, 6);
            assert!((3..=6).contains(&i));
        }
    }
}
