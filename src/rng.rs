//! A small, fast, reproducible random-number generator (Marsaglia's xorshift64) for setups,
//! tests and analysis: the same seed gives the same numbers on every machine.

use crate::particles::V3;

/// A small deterministic pseudo-random generator (xorshift64), for reproducible test and
/// benchmark particle sets.
pub struct XorShift(pub u64);

impl XorShift {
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A uniformly distributed unit vector.
    pub fn direction(&mut self) -> V3 {
        let ct = 2.0 * self.next_f64() - 1.0;
        let ph = std::f64::consts::TAU * self.next_f64();
        let st = (1.0 - ct * ct).sqrt();
        V3::new(st * ph.cos(), st * ph.sin(), ct)
    }
}
