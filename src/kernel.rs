//! The M4 cubic spline kernel in 3D (support 2h) — physics.md "Kernel"; Price (2012) eq. 6.
//!
//! W(r, h) = f(q) / (π h³), q = r/h. Everything is written in q so that the density and force
//! loops compute q once per pair.

use std::f64::consts::PI;

/// Kernel support in units of h.
pub const RADKERN: f64 = 2.0;
pub const RADKERN2: f64 = RADKERN * RADKERN;
/// Normalisation of f(q) in 3D.
pub const CNORM: f64 = 1.0 / PI;

/// f(q), the dimensionless kernel shape.
#[inline(always)]
pub fn f(q: f64) -> f64 {
    if q < 1.0 {
        1.0 - 1.5 * q * q + 0.75 * q * q * q
    } else if q < 2.0 {
        let t = 2.0 - q;
        0.25 * t * t * t
    } else {
        0.0
    }
}

/// f'(q) = df/dq.
#[inline(always)]
pub fn df(q: f64) -> f64 {
    if q < 1.0 {
        -3.0 * q + 2.25 * q * q
    } else if q < 2.0 {
        let t = 2.0 - q;
        -0.75 * t * t
    } else {
        0.0
    }
}

/// f(q) and f'(q) together (one branch for both).
#[inline(always)]
pub fn f_and_df(q: f64) -> (f64, f64) {
    if q < 1.0 {
        let q2 = q * q;
        (1.0 - 1.5 * q2 + 0.75 * q2 * q, -3.0 * q + 2.25 * q2)
    } else if q < 2.0 {
        let t = 2.0 - q;
        (0.25 * t * t * t, -0.75 * t * t)
    } else {
        (0.0, 0.0)
    }
}

/// W(r, h).
#[inline]
pub fn w(r: f64, h: f64) -> f64 {
    CNORM * f(r / h) / (h * h * h)
}

/// F(r, h) with ∇_a W_ab = r̂ F: F = f'(q) / (π h⁴).
#[inline]
pub fn grad_w(r: f64, h: f64) -> f64 {
    CNORM * df(r / h) / (h * h * h * h)
}

/// ∂W/∂h = −[3 f(q) + q f'(q)] / (π h⁴).
#[inline]
pub fn dw_dh(r: f64, h: f64) -> f64 {
    let q = r / h;
    let (fq, dfq) = f_and_df(q);
    -CNORM * (3.0 * fq + q * dfq) / (h * h * h * h)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ W dV = 1 (radial quadrature, Simpson).
    #[test]
    fn normalised() {
        let n = 20000;
        let h = 0.7;
        let dr = RADKERN * h / n as f64;
        let mut s = 0.0;
        for i in 0..=n {
            let r = i as f64 * dr;
            let wgt = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            s += wgt * 4.0 * PI * r * r * w(r, h);
        }
        s *= dr / 3.0;
        assert!((s - 1.0).abs() < 1e-10, "∫W = {s}");
    }

    /// F is the derivative of W, and ∂W/∂h matches a finite difference.
    #[test]
    fn gradients_match_finite_differences() {
        let h = 1.3;
        for i in 1..40 {
            let r = i as f64 * 0.065;
            let e = 1e-6;
            let fd = (w(r + e, h) - w(r - e, h)) / (2.0 * e);
            assert!((grad_w(r, h) - fd).abs() < 1e-7, "r={r}");
            let fdh = (w(r, h + e) - w(r, h - e)) / (2.0 * e);
            assert!((dw_dh(r, h) - fdh).abs() < 1e-7, "r={r}");
        }
    }

    #[test]
    fn continuous_at_breaks() {
        for q in [1.0f64, 2.0] {
            assert!((f(q - 1e-12) - f(q + 1e-12)).abs() < 1e-10);
            assert!((df(q - 1e-12) - df(q + 1e-12)).abs() < 1e-10);
        }
    }
}
