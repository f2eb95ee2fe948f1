//! Direct-summation gravity, O(N²), with the same softening as the tree: the reference the tree
//! is tested and benchmarked against (never used by a run).
//!
//! a_a = −G Σ_b m_b ½[φ'(r, h_a) + φ'(r, h_b)] r̂ (plain 1/r² beyond both supports);
//! Φ_a = G Σ_{b≠a} m_b φ(r, h_a) + G m_a φ(0, h_a) (Phantom's potential, self term included).

use super::softening;
use crate::particles::{Particles, V3};
use rayon::prelude::*;

/// Accelerations and potentials Φ_a (per unit mass) of every live particle.
pub fn direct(p: &Particles, g: f64) -> (Vec<V3>, Vec<f64>) {
    let n = p.len();
    (0..n)
        .into_par_iter()
        .map(|a| {
            if p.h[a] <= 0.0 {
                return (V3::zeros(), 0.0);
            }
            let ha = p.h[a];
            let mut acc = V3::zeros();
            let mut pot = p.mass(a) * softening::potential(0.0, ha);
            for b in 0..n {
                if b == a || p.h[b] <= 0.0 {
                    continue;
                }
                let d = p.pos[a] - p.pos[b];
                let r = d.norm();
                let hb = p.h[b];
                let mb = p.mass(b);
                let f = 0.5 * (softening::force(r, ha) + softening::force(r, hb));
                acc -= d * (mb * f / r);
                pot += mb * softening::potential(r, ha);
            }
            (acc * g, pot * g)
        })
        .unzip()
}
