//! SPH kernels in 3D — physics.md "Kernel"; Price (2012) §2.1. The M4 cubic spline (support 2h,
//! h_fact = 1.2, ≈ 58 neighbours) is the default; the M6 quintic spline (support 3h, h_fact = 1.0,
//! ≈ 113 neighbours) is what Phantom's shock-tube setup is built with.
//!
//! W(r, h) = C f(q) / h³, q = r/h; ∇_a W_ab = r̂ F with F = C f'(q) / h⁴;
//! ∂W/∂h = −C [3 f(q) + q f'(q)] / h⁴. The loops are generic over [`Kernel`], so each kernel gets
//! its own compiled inner loops with no per-pair branch on the kind.

use crate::lanes::{F4, LANES};
use std::f64::consts::PI;

pub trait Kernel: Copy + Send + Sync + 'static {
    /// Support radius in units of h.
    const RADKERN: f64;
    const RADKERN2: f64 = Self::RADKERN * Self::RADKERN;
    /// Normalisation C of f(q) in 3D.
    const CNORM: f64;
    /// f(q) and f'(q).
    fn f_and_df(q: f64) -> (f64, f64);
    fn df(q: f64) -> f64 {
        Self::f_and_df(q).1
    }
    /// f'(q) in four lanes (lane by lane unless a kernel writes it branch-free).
    #[inline(always)]
    fn df4(q: F4) -> F4 {
        let a = q.to_array();
        F4::new(std::array::from_fn::<f64, LANES, _>(|l| Self::df(a[l])))
    }
    fn w(r: f64, h: f64) -> f64 {
        Self::CNORM * Self::f_and_df(r / h).0 / (h * h * h)
    }
    fn grad_w(r: f64, h: f64) -> f64 {
        Self::CNORM * Self::df(r / h) / (h * h * h * h)
    }
    fn dw_dh(r: f64, h: f64) -> f64 {
        let q = r / h;
        let (f, df) = Self::f_and_df(q);
        -Self::CNORM * (3.0 * f + q * df) / (h * h * h * h)
    }
}

/// M4 cubic spline: f = 1 − 3/2 q² + 3/4 q³ (q < 1); ¼ (2 − q)³ (q < 2); C = 1/π.
#[derive(Clone, Copy, Debug, Default)]
pub struct Cubic;

impl Kernel for Cubic {
    const RADKERN: f64 = 2.0;
    const CNORM: f64 = 1.0 / PI;
    #[inline(always)]
    fn f_and_df(q: f64) -> (f64, f64) {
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
    #[inline(always)]
    fn df(q: f64) -> f64 {
        if q < 1.0 {
            -3.0 * q + 2.25 * q * q
        } else if q < 2.0 {
            let t = 2.0 - q;
            -0.75 * t * t
        } else {
            0.0
        }
    }
    /// [`Cubic::df`] branch-free: both pieces computed, the one that applies selected (each
    /// lane's value is the scalar one's, bit for bit).
    #[inline(always)]
    fn df4(q: F4) -> F4 {
        let inner = -3.0 * q + 2.25 * q * q;
        let t = 2.0 - q;
        let outer = -0.75 * t * t;
        let two = F4::splat(2.0);
        q.lt(F4::splat(1.0))
            .select(inner, q.lt(two).select(outer, F4::default()))
    }
}

/// M6 quintic spline: f = (3−q)⁵ − 6(2−q)⁵ + 15(1−q)⁵ with terms dropped beyond their
/// support; C = 1/(120π).
#[derive(Clone, Copy, Debug, Default)]
pub struct Quintic;

impl Kernel for Quintic {
    const RADKERN: f64 = 3.0;
    const CNORM: f64 = 1.0 / (120.0 * PI);
    #[inline(always)]
    fn f_and_df(q: f64) -> (f64, f64) {
        let p5 = |t: f64| {
            let t2 = t * t;
            (t2 * t2 * t, -5.0 * t2 * t2)
        };
        if q < 1.0 {
            let (a, da) = p5(3.0 - q);
            let (b, db) = p5(2.0 - q);
            let (c, dc) = p5(1.0 - q);
            (a - 6.0 * b + 15.0 * c, da - 6.0 * db + 15.0 * dc)
        } else if q < 2.0 {
            let (a, da) = p5(3.0 - q);
            let (b, db) = p5(2.0 - q);
            (a - 6.0 * b, da - 6.0 * db)
        } else if q < 3.0 {
            p5(3.0 - q)
        } else {
            (0.0, 0.0)
        }
    }
}

/// The one place a run-time kernel choice becomes a type: `with_kernel!(kind, K => expr)`
/// evaluates `expr` with the type alias `K` naming the [`Kernel`] of `kind`, so the passes'
/// loops are compiled once per kernel (generic) and chosen here.
#[macro_export]
macro_rules! with_kernel {
    ($kind:expr, $K:ident => $body:expr) => {
        match $kind {
            $crate::kernel::KernelKind::Cubic => {
                type $K = $crate::kernel::Cubic;
                $body
            }
            $crate::kernel::KernelKind::Quintic => {
                type $K = $crate::kernel::Quintic;
                $body
            }
        }
    };
}

/// The run-time choice of kernel (`.in` key `kernel`, default cubic).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum KernelKind {
    #[default]
    Cubic,
    Quintic,
}

impl KernelKind {
    pub fn name(self) -> &'static str {
        match self {
            KernelKind::Cubic => "cubic",
            KernelKind::Quintic => "quintic",
        }
    }
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "cubic" | "m4" => Some(KernelKind::Cubic),
            "quintic" | "m6" => Some(KernelKind::Quintic),
            _ => None,
        }
    }
    pub fn radkern(self) -> f64 {
        crate::with_kernel!(self, K => K::RADKERN)
    }
}

/// Cubic-spline conveniences used outside the hot loops.
pub fn w(r: f64, h: f64) -> f64 {
    Cubic::w(r, h)
}

#[cfg(test)]
mod tests {
    #[test]
    fn four_lane_cubic_derivative_is_the_scalar_one() {
        for i in 0..50 {
            let q = [0.0, 0.999, 0.04 * i as f64, 1.0 + 0.03 * i as f64];
            let d4 = Cubic::df4(F4::new(q)).to_array();
            for l in 0..4 {
                assert_eq!(d4[l], Cubic::df(q[l]), "q = {}", q[l]);
            }
        }
    }

    use super::*;

    fn check<K: Kernel>() {
        // ∫ W dV = 1 (Simpson in r)
        let n = 30000;
        let h = 0.7;
        let dr = K::RADKERN * h / n as f64;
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
            s += wgt * 4.0 * PI * r * r * K::w(r, h);
        }
        s *= dr / 3.0;
        assert!((s - 1.0).abs() < 1e-10, "∫W = {s}");
        // F and ∂W/∂h against finite differences
        for i in 1..60 {
            let r = i as f64 * K::RADKERN * h / 60.0;
            let e = 1e-6;
            let fd = (K::w(r + e, h) - K::w(r - e, h)) / (2.0 * e);
            assert!((K::grad_w(r, h) - fd).abs() < 1e-6, "r={r}");
            let fdh = (K::w(r, h + e) - K::w(r, h - e)) / (2.0 * e);
            assert!((K::dw_dh(r, h) - fdh).abs() < 1e-6, "r={r}");
        }
        // smooth at the breaks
        for q in 1..(K::RADKERN as usize + 1) {
            let q = q as f64;
            let (a, da) = K::f_and_df(q - 1e-12);
            let (b, db) = K::f_and_df(q + 1e-12);
            assert!((a - b).abs() < 1e-9 && (da - db).abs() < 1e-8);
        }
    }

    #[test]
    fn cubic_normalised_and_consistent() {
        check::<Cubic>();
    }
    #[test]
    fn quintic_normalised_and_consistent() {
        check::<Quintic>();
    }
}
