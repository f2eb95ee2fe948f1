//! A divergence-free Gaussian random velocity field with power spectrum P(k) ∝ k^n (n = −4 for
//! the supersonic turbulence of molecular clouds; Bate, Bonnell & Bromm 2003), built as a sum of
//! Fourier modes on the integer wavevectors 1 ≤ |k| ≤ k_max of a periodic box of side L: each
//! mode has Gaussian random cosine and sine amplitudes of variance P(k), projected
//! perpendicular to k, so that ∇·v = 0 exactly.

use super::cloud::gaussian;
use crate::particles::V3;
use crate::rng::XorShift;
use rayon::prelude::*;

struct Mode {
    k: V3,
    a: V3,
    b: V3,
}

/// Velocities at `pos` (unnormalised: scale them afterwards).
pub fn velocity_field(pos: &[V3], box_size: f64, k_max: i64, power: f64, seed: u64) -> Vec<V3> {
    let mut rng = XorShift(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut modes = Vec::new();
    let kf = std::f64::consts::TAU / box_size;
    for i in -k_max..=k_max {
        for j in -k_max..=k_max {
            for l in 0..=k_max {
                // one of each ±k pair (the field is real)
                if l == 0 && (j < 0 || (j == 0 && i <= 0)) {
                    continue;
                }
                let kn = ((i * i + j * j + l * l) as f64).sqrt();
                if kn > k_max as f64 {
                    continue;
                }
                let amp = kn.powf(0.5 * power);
                let khat = V3::new(i as f64, j as f64, l as f64) / kn;
                let mut draw = || {
                    let v = V3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng));
                    let v = v - khat * v.dot(&khat);
                    v * amp
                };
                let a = draw();
                let b = draw();
                modes.push(Mode {
                    k: khat * kn * kf,
                    a,
                    b,
                });
            }
        }
    }
    pos.par_iter()
        .map(|x| {
            let mut v = V3::zeros();
            for m in &modes {
                let ph = m.k.dot(x);
                v += m.a * ph.cos() + m.b * ph.sin();
            }
            v
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∇·v = 0: the flux of v through a small closed cube vanishes to truncation error.
    #[test]
    fn field_is_divergence_free() {
        let h = 1e-4;
        let c = V3::new(0.13, -0.27, 0.31);
        let pts: Vec<V3> = [
            V3::new(h, 0.0, 0.0),
            V3::new(-h, 0.0, 0.0),
            V3::new(0.0, h, 0.0),
            V3::new(0.0, -h, 0.0),
            V3::new(0.0, 0.0, h),
            V3::new(0.0, 0.0, -h),
        ]
        .iter()
        .map(|d| c + d)
        .collect();
        let v = velocity_field(&pts, 2.0, 6, -4.0, 3);
        let div = (v[0][0] - v[1][0] + v[2][1] - v[3][1] + v[4][2] - v[5][2]) / (2.0 * h);
        let scale = v[0].norm() / 0.1;
        assert!(div.abs() < 1e-6 * scale, "div v = {div}, |v|/L = {scale}");
    }
}
