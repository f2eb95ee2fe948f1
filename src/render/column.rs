//! Column density maps: Σ(x, y) = Σ_j m_j / h_j² F(|R − R_j| / h_j), where
//! F(q) = ∫ W(√(q² + ζ²)) dζ is the engine's kernel (kernel.rs, dimensionless, C_norm included)
//! integrated exactly along the line of sight — the quantity Splash draws for a 3D projection.
//! F is tabulated once by quadrature of the kernel itself (no second copy of the spline).
//!
//! Each particle is drawn with h_r = max(h, Δ/2) for pixel size Δ, and its footprint is
//! normalised so that its pixels add up to m exactly (a particle smaller than a pixel would
//! otherwise be missed or counted several times): the map holds the mass of the particles
//! inside it to round-off. Rows are split into bands rendered in parallel, each from its own
//! particle list in particle order, so the map is the same for any thread count.

use crate::kernel::{Cubic, Kernel};
use rayon::prelude::*;
use std::sync::OnceLock;

const NTAB: usize = 2048;

/// F on NTAB + 1 points equally spaced in q² over [0, R_kern²] (the cubic spline's support,
/// q ≤ 2): the pixel loop then needs no square root.
fn table() -> &'static [f64] {
    static T: OnceLock<Vec<f64>> = OnceLock::new();
    T.get_or_init(|| {
        let rk2 = Cubic::RADKERN2;
        (0..=NTAB)
            .map(|k| {
                let q2 = rk2 * k as f64 / NTAB as f64;
                let zmax = (rk2 - q2).max(0.0).sqrt();
                // Simpson's rule in ζ ∈ [0, ζ_max]; F is even in ζ
                let n = 256;
                let dz = zmax / n as f64;
                let f = |z: f64| Cubic::CNORM * Cubic::f_and_df((q2 + z * z).sqrt()).0;
                let mut sum = f(0.0) + f(zmax);
                for i in 1..n {
                    sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as f64 * dz);
                }
                2.0 * sum * dz / 3.0
            })
            .collect()
    })
}

/// F at q² by linear interpolation in the table; 0 beyond the support.
#[inline]
pub fn column_kernel_q2(q2: f64) -> f64 {
    let t = table();
    let x = q2 * (NTAB as f64 / Cubic::RADKERN2);
    if x >= NTAB as f64 {
        return 0.0;
    }
    let k = x as usize;
    let f = x - k as f64;
    t[k] * (1.0 - f) + t[k + 1] * f
}

/// F(q), the kernel integrated along the line of sight.
pub fn column_kernel(q: f64) -> f64 {
    column_kernel_q2(q * q)
}

/// A map of `nx` × `ny` pixels of size Δx × Δy covering [x0, x0 + nx Δx) × [y0, y0 + ny Δy);
/// row 0 is the lowest y.
#[derive(Clone, Debug)]
pub struct Map {
    pub x0: f64,
    pub y0: f64,
    pub dx: f64,
    pub dy: f64,
    pub nx: usize,
    pub ny: usize,
    pub data: Vec<f64>,
}

/// Rows per parallel band.
const BAND: usize = 16;

/// Σ on the map from particles at projected positions `(px, py)` with masses `m` and
/// smoothing lengths `h` (h ≤ 0: not drawn).
pub fn column_density(
    px: &[f64],
    py: &[f64],
    m: &[f64],
    h: &[f64],
    (x0, y0): (f64, f64),
    (dx, dy): (f64, f64),
    (nx, ny): (usize, usize),
) -> Map {
    let rk = Cubic::RADKERN;
    // the smallest drawn smoothing length: half the larger pixel side
    let hfloor = 0.5 * dx.max(dy);
    let nb = ny.div_ceil(BAND);
    // the particles each band needs, in particle order
    let mut bands: Vec<Vec<u32>> = vec![Vec::new(); nb];
    for j in 0..px.len() {
        if h[j] <= 0.0 || m[j] == 0.0 {
            continue;
        }
        let r = rk * h[j].max(hfloor);
        let (jy0, jy1) = ((py[j] - r - y0) / dy, (py[j] + r - y0) / dy);
        let (jx0, jx1) = ((px[j] - r - x0) / dx, (px[j] + r - x0) / dx);
        if jy1 < 0.0 || jx1 < 0.0 || jy0 >= ny as f64 || jx0 >= nx as f64 {
            continue;
        }
        let b0 = (jy0.max(0.0) as usize) / BAND;
        let b1 = ((jy1 as usize).min(ny - 1)) / BAND;
        for b in bands.iter_mut().take(b1 + 1).skip(b0) {
            b.push(j as u32);
        }
    }
    // each particle's factor: m/h_r² when its footprint spans many pixels (the sampled kernel
    // then integrates to one to ≪ 1e-3), else m over the sampled footprint's sum, so that
    // small particles keep their mass exactly
    let footprint = |j: usize| {
        let hr = h[j].max(hfloor);
        let r = rk * hr;
        (
            hr,
            ((px[j] - r - x0) / dx).floor() as i64,
            ((px[j] + r - x0) / dx).ceil() as i64,
            ((py[j] - r - y0) / dy).floor() as i64,
            ((py[j] + r - y0) / dy).ceil() as i64,
        )
    };
    // the kernel averaged over the pixel's area on s × s points (s = 1, the centre, once the
    // particle spans several pixels): this is what Splash's exact rendering integrates, and it
    // matters where h is comparable to a pixel
    let subsamples = |hr: f64| ((4.0 * dx.max(dy) / hr).ceil() as i64).clamp(1, 8);
    let weight = |j: usize, hinv2: f64, s: i64, ix: i64, iy: i64| {
        let ex0 = x0 + ix as f64 * dx - px[j];
        let ey0 = y0 + iy as f64 * dy - py[j];
        let inv = 1.0 / s as f64;
        let mut w = 0.0;
        for b in 0..s {
            let ey = ey0 + (b as f64 + 0.5) * inv * dy;
            for a in 0..s {
                let ex = ex0 + (a as f64 + 0.5) * inv * dx;
                w += column_kernel_q2((ex * ex + ey * ey) * hinv2);
            }
        }
        w * inv * inv
    };
    // the pixels of row iy that reach into particle j's support circle (the same set for the
    // normalisation and the deposit, so the two agree exactly)
    let chord = |j: usize, hr: f64, iy: i64| {
        let ey = (y0 + (iy as f64 + 0.5) * dy - py[j]).abs();
        let ey = (ey - 0.5 * dy).max(0.0);
        let half = (rk * rk * hr * hr - ey * ey).max(0.0).sqrt();
        (
            ((px[j] - half - x0) / dx).floor() as i64,
            ((px[j] + half - x0) / dx).ceil() as i64,
        )
    };
    let scale: Vec<f64> = (0..px.len())
        .into_par_iter()
        .map(|j| {
            if h[j] <= 0.0 || m[j] == 0.0 {
                return 0.0;
            }
            let (hr, ix0, ix1, iy0, iy1) = footprint(j);
            if rk * hr > 8.0 * dx.min(dy) {
                return m[j] / (hr * hr);
            }
            let hinv2 = 1.0 / (hr * hr);
            let sub = subsamples(hr);
            let mut norm = 0.0;
            for iy in iy0..iy1 {
                let (xa, xb) = chord(j, hr, iy);
                for ix in xa.max(ix0)..xb.min(ix1) {
                    norm += weight(j, hinv2, sub, ix, iy);
                }
            }
            // Σ pixels × Δx Δy = m
            if norm > 0.0 {
                m[j] / (norm * dx * dy)
            } else {
                0.0
            }
        })
        .collect();
    let mut data = vec![0.0; nx * ny];
    data.par_chunks_mut(BAND * nx)
        .zip(bands.par_iter())
        .enumerate()
        .for_each(|(b, (rows, list))| {
            let row0 = b * BAND;
            let nrows = rows.len() / nx;
            for &j in list {
                let j = j as usize;
                let (hr, ix0, ix1, iy0, iy1) = footprint(j);
                let hinv2 = 1.0 / (hr * hr);
                let sub = subsamples(hr);
                let ya = iy0.max(row0 as i64);
                let yb = iy1.min((row0 + nrows) as i64);
                for iy in ya..yb {
                    let (xa, xb) = chord(j, hr, iy);
                    let (xa, xb) = (xa.max(ix0).max(0), xb.min(ix1).min(nx as i64));
                    let row = &mut rows[(iy as usize - row0) * nx..][..nx];
                    for ix in xa..xb {
                        row[ix as usize] += scale[j] * weight(j, hinv2, sub, ix, iy);
                    }
                }
            }
        });
    Map {
        x0,
        y0,
        dx,
        dy,
        nx,
        ny,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// F integrates to one over the plane: ∫ F(q) 2π q dq = 1.
    #[test]
    fn column_kernel_is_normalised() {
        let n = 20000;
        let dq = 2.0 / n as f64;
        let s: f64 = (0..n)
            .map(|k| {
                let q = (k as f64 + 0.5) * dq;
                column_kernel(q) * 2.0 * std::f64::consts::PI * q * dq
            })
            .sum();
        assert!((s - 1.0).abs() < 1e-4, "{s}");
        // F(0) = 2 ∫₀² W(ζ) dζ = 3/(2π) for the M4 spline
        assert!((column_kernel(0.0) - 1.5 / std::f64::consts::PI).abs() < 1e-6);
    }

    /// One particle far from the edges: the map holds its mass — to the sampling of the
    /// kernel (≪ 1e-3) for one spanning many pixels, exactly for a small one (h ≤ a few Δ,
    /// normalised over its footprint), even one much smaller than a pixel.
    #[test]
    fn mass_is_kept() {
        for (h, tol) in [(0.3, 1e-5), (0.05, 1e-12), (1e-4, 1e-12)] {
            let map = column_density(
                &[0.1],
                &[-0.2],
                &[2.0],
                &[h],
                (-1.0, -1.0),
                (0.02, 0.02),
                (100, 100),
            );
            let total: f64 = map.data.iter().sum::<f64>() * 0.02 * 0.02;
            assert!((total - 2.0).abs() < tol * 2.0, "h = {h}: {total}");
        }
    }
}
