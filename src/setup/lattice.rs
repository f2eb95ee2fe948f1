//! Particle lattices. The close-packed (hexagonal) lattice is Phantom's default for shocks and
//! blasts: rows offset by dx/2 spaced dx√3/2, layers offset by (dx/2, dy/3) spaced dx√6/3, so the
//! number density is √2/dx³. Even row and layer counts make it periodic.

use crate::particles::V3;

/// Row spacing of the close-packed lattice for in-row spacing dx.
pub fn dy_of(dx: f64) -> f64 {
    dx * 3f64.sqrt() / 2.0
}
/// Layer spacing.
pub fn dz_of(dx: f64) -> f64 {
    dx * (6f64).sqrt() / 3.0
}

/// nx × ny × nz close-packed sites starting at `min` with in-row spacing dx; the lattice spans
/// nx dx × ny dy × nz dz.
pub fn close_packed(min: V3, nx: usize, ny: usize, nz: usize, dx: f64) -> Vec<V3> {
    let dy = dy_of(dx);
    let dz = dz_of(dx);
    let mut v = Vec::with_capacity(nx * ny * nz);
    for k in 0..nz {
        let kb = (k % 2) as f64;
        for j in 0..ny {
            let jo = (j % 2) as f64;
            for i in 0..nx {
                let x = min[0] + (i as f64 + 0.25 + 0.5 * ((jo + kb) % 2.0)) * dx;
                let y = min[1] + (j as f64 + 0.25 + kb / 3.0) * dy;
                let z = min[2] + (k as f64 + 0.5) * dz;
                v.push(V3::new(x, y, z));
            }
        }
    }
    v
}

/// Nearest even count of rows of spacing `d` that fill length `l` (at least 2).
pub fn even_count(l: f64, d: f64) -> usize {
    (((l / d) / 2.0).round() as usize).max(1) * 2
}

/// ρ_SPH / ρ_true for a particle deep inside an infinite close-packed lattice, with the h–ρ
/// relation h = h_fact (m/ρ)^{1/3} solved exactly (cubic spline). The kernel estimate of a
/// lattice's density is biased (−0.29% at h_fact = 1.2); setups divide the particle mass by this
/// factor so that the SPH density of the unperturbed state is the one asked for.
pub fn close_packed_density_bias<K: crate::kernel::Kernel>(hfact: f64) -> f64 {
    let dx = 1.0;
    let n_true = 2f64.sqrt() / (dx * dx * dx);
    let pts = close_packed(
        V3::new(-8.0, -8.0 * dy_of(dx), -8.0 * dz_of(dx)),
        16,
        16,
        16,
        dx,
    );
    // the lattice site nearest the middle serves as the probe
    let centre = pts
        .iter()
        .min_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
        .copied()
        .unwrap_or_default();
    let mut h = hfact * (1.0 / n_true).cbrt();
    let mut nsum = n_true;
    for _ in 0..200 {
        nsum = pts.iter().map(|p| K::w((p - centre).norm(), h)).sum();
        let hn = hfact * (1.0 / nsum).cbrt();
        if ((hn - h) / h).abs() < 1e-13 {
            break;
        }
        h = hn;
    }
    nsum / n_true
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn close_packed_bias_matches_direct_sum() {
        // independent check by a Python lattice sum: 0.997084 at h_fact = 1.2
        assert!((close_packed_density_bias::<crate::kernel::Cubic>(1.2) - 0.997084).abs() < 2e-5);
    }
}
