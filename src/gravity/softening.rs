//! Gravitational softening with the cubic-spline kernel — physics.md "Self-gravity";
//! Price & Monaghan (2007) eqs. A1–A4: the force and potential of a unit mass spread with the
//! kernel. φ'(r, h) = ψ'(q)/h², φ(r, h) = ψ(q)/h, ∂φ/∂h = −[ψ(q) + q ψ'(q)]/h²; beyond 2h they
//! are exactly 1/r² and −1/r.

use crate::lanes::F4;

/// ψ'(q): the softened force kernel (enclosed-mass fraction / q²).
#[inline]
pub fn dpsi(q: f64) -> f64 {
    if q < 1.0 {
        let q2 = q * q;
        q * (4.0 / 3.0 - 1.2 * q2 + 0.5 * q2 * q)
    } else if q < 2.0 {
        let q2 = q * q;
        8.0 / 3.0 * q - 3.0 * q2 + 1.2 * q2 * q - q2 * q2 / 6.0 - 1.0 / (15.0 * q2)
    } else {
        1.0 / (q * q)
    }
}

/// ψ(q): the softened potential kernel (negative).
#[inline]
pub fn psi(q: f64) -> f64 {
    if q < 1.0 {
        let q2 = q * q;
        2.0 / 3.0 * q2 - 0.3 * q2 * q2 + 0.1 * q2 * q2 * q - 1.4
    } else if q < 2.0 {
        let q2 = q * q;
        4.0 / 3.0 * q2 - q2 * q + 0.3 * q2 * q2 - q2 * q2 * q / 30.0 - 1.6 + 1.0 / (15.0 * q)
    } else {
        -1.0 / q
    }
}

/// Softened force magnitude per unit mass and G: φ'(r, h), so that a = −G m φ' r̂.
#[inline]
pub fn force(r: f64, h: f64) -> f64 {
    dpsi(r / h) / (h * h)
}

/// Softened potential per unit mass and G: φ(r, h).
#[inline]
pub fn potential(r: f64, h: f64) -> f64 {
    psi(r / h) / h
}

/// ∂φ/∂h at fixed r.
#[inline]
pub fn dpot_dh(r: f64, h: f64) -> f64 {
    let q = r / h;
    -(psi(q) + q * dpsi(q)) / (h * h)
}

/// ψ(q) + q ψ'(q), so that ∂φ/∂h = −[ψ + q ψ']/h²: the 1/q terms of the two cancel, leaving a
/// polynomial on each interval (no division in the density loop), and 0 beyond q = 2.
#[inline(always)]
pub fn psi_plus_q_dpsi(q: f64) -> f64 {
    let q2 = q * q;
    if q < 1.0 {
        2.0 * q2 - 1.5 * q2 * q2 + 0.6 * q2 * q2 * q - 1.4
    } else if q < 2.0 {
        4.0 * q2 - 4.0 * q2 * q + 1.5 * q2 * q2 - 0.2 * q2 * q2 * q - 1.6
    } else {
        0.0
    }
}

/// ψ'(q) given 1/q as well, so that the pair loop, which has 1/r and 1/h, divides nothing.
#[inline(always)]
fn dpsi_recip(q: f64, qinv: f64) -> f64 {
    let q2 = q * q;
    if q < 1.0 {
        q * (4.0 / 3.0 - 1.2 * q2 + 0.5 * q2 * q)
    } else if q < 2.0 {
        8.0 / 3.0 * q - 3.0 * q2 + 1.2 * q2 * q - q2 * q2 / 6.0 - qinv * qinv * (1.0 / 15.0)
    } else {
        qinv * qinv
    }
}

/// ψ(q) given 1/q as well.
#[inline(always)]
fn psi_recip(q: f64, qinv: f64) -> f64 {
    let q2 = q * q;
    if q < 1.0 {
        2.0 / 3.0 * q2 - 0.3 * q2 * q2 + 0.1 * q2 * q2 * q - 1.4
    } else if q < 2.0 {
        4.0 / 3.0 * q2 - q2 * q + 0.3 * q2 * q2 - q2 * q2 * q / 30.0 - 1.6 + qinv * (1.0 / 15.0)
    } else {
        -qinv
    }
}

/// Pairs closer than this fraction of the smaller smoothing length count as coincident: the
/// tree's plain near-field sum leaves them out and [`pair_correction_recip`] gives their whole
/// softened force and potential. Two particles put at one position drift apart by round-off;
/// at such r the tree's +1/r² and the correction's −1/r², computed from coordinates that differ
/// in their last bits, no longer cancel, and the leftover (of order ε_pos/r × 1/r², ε_pos the
/// rounding of the coordinates) would fling them apart. At r = 10⁻² h that leftover is below
/// 10⁻³ of a typical pair force even for coordinates 10⁶ h from the origin.
pub const COINCIDENT: f64 = 1e-2;

/// The softened pair force and potential minus the plain ones, for a pair closer than
/// 2 max(h_a, h_b): (½[φ'(r,h_a) + φ'(r,h_b)] − 1/r², φ(r,h_a) + 1/r). Both vanish beyond the
/// supports; the force part is symmetric in a, b, so the pair forces stay antisymmetric.
#[inline]
pub fn pair_correction(r: f64, ha: f64, hb: f64) -> (f64, f64) {
    pair_correction_recip(r, 1.0 / r, ha, 1.0 / ha, hb, 1.0 / hb)
}

/// [`pair_correction`] from the reciprocals 1/r, 1/h_a, 1/h_b the force loop already holds
/// (1/q = h/r): no division in the pair loop.
#[inline(always)]
pub fn pair_correction_recip(
    r: f64,
    rinv: f64,
    ha: f64,
    ha1: f64,
    hb: f64,
    hb1: f64,
) -> (f64, f64) {
    let (qa, qainv) = (r * ha1, ha * rinv);
    let fa = dpsi_recip(qa, qainv) * ha1 * ha1;
    let fb = dpsi_recip(r * hb1, hb * rinv) * hb1 * hb1;
    let e = COINCIDENT * ha.min(hb);
    if r * r <= e * e {
        // the tree left this pair out (fmm::NearBuf::sum): the softened terms alone, which
        // inside q < 1 are polynomials in q (no 1/r in them)
        return (0.5 * (fa + fb), psi_recip(qa, qainv) * ha1);
    }
    (
        0.5 * (fa + fb) - rinv * rinv,
        psi_recip(qa, qainv) * ha1 + rinv,
    )
}

/// [`pair_correction_recip`] for four pairs at once, branch-free: every piece computed and
/// the one that applies selected, so each lane's value is the scalar function's, bit for bit.
/// A lane with r = 0 (and 1/r passed as 0) gets the coincident pair's terms.
#[inline(always)]
pub fn pair_correction4(r: F4, rinv: F4, ha: f64, ha1: f64, hb: F4, hb1: F4) -> (F4, F4) {
    let (qa, qainv) = (r * ha1, ha * rinv);
    let fa = dpsi4(qa, qainv) * ha1 * ha1;
    let fb = dpsi4(r * hb1, hb * rinv) * hb1 * hb1;
    let e = COINCIDENT * F4::splat(ha).min(hb);
    let coincident = (r * r).le(e * e);
    let soft = 0.5 * (fa + fb);
    let pot = psi4(qa, qainv) * ha1;
    (
        coincident.select(soft, soft - rinv * rinv),
        coincident.select(pot, pot + rinv),
    )
}

/// [`dpsi_recip`] in four lanes.
#[inline(always)]
fn dpsi4(q: F4, qinv: F4) -> F4 {
    let q2 = q * q;
    let inner = q * (4.0 / 3.0 - 1.2 * q2 + 0.5 * q2 * q);
    let mid = 8.0 / 3.0 * q - 3.0 * q2 + 1.2 * q2 * q - q2 * q2 / 6.0 - qinv * qinv * (1.0 / 15.0);
    let outer = qinv * qinv;
    q.lt(F4::splat(1.0))
        .select(inner, q.lt(F4::splat(2.0)).select(mid, outer))
}

/// [`psi_recip`] in four lanes.
#[inline(always)]
fn psi4(q: F4, qinv: F4) -> F4 {
    let q2 = q * q;
    let inner = 2.0 / 3.0 * q2 - 0.3 * q2 * q2 + 0.1 * q2 * q2 * q - 1.4;
    let mid =
        4.0 / 3.0 * q2 - q2 * q + 0.3 * q2 * q2 - q2 * q2 * q / 30.0 - 1.6 + qinv * (1.0 / 15.0);
    let outer = -qinv;
    q.lt(F4::splat(1.0))
        .select(inner, q.lt(F4::splat(2.0)).select(mid, outer))
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn continuous_and_consistent() {
        for q in [1.0f64, 2.0] {
            assert!((psi(q - 1e-10) - psi(q + 1e-10)).abs() < 1e-8, "psi at {q}");
            assert!(
                (dpsi(q - 1e-10) - dpsi(q + 1e-10)).abs() < 1e-8,
                "dpsi at {q}"
            );
        }
        for i in 1..60 {
            let q = i as f64 * 0.05;
            let e = 1e-6;
            let fd = (psi(q + e) - psi(q - e)) / (2.0 * e);
            assert!((fd - dpsi(q)).abs() < 1e-7, "q = {q}: {fd} vs {}", dpsi(q));
            let (r, h) = (q * 0.7, 0.7);
            let fdh = (potential(r, h + e) - potential(r, h - e)) / (2.0 * e);
            assert!((fdh - dpot_dh(r, h)).abs() < 1e-6);
        }
        // the kernel's enclosed mass: ψ'(q) q² = 4π ∫₀^q f(s) s² ds / π
        for i in 0..70 {
            let q = i as f64 * 0.04 + 1e-3;
            let want = psi(q) + q * dpsi(q);
            assert!((psi_plus_q_dpsi(q) - want).abs() < 1e-12, "q = {q}");
        }
        // the reciprocal form used by the pair loop agrees with the plain one
        for i in 1..70 {
            let r = i as f64 * 0.04;
            let (a, b) = pair_correction(r, 0.7, 0.9);
            let (fa, fb) = (force(r, 0.7), force(r, 0.9));
            let want = (0.5 * (fa + fb) - 1.0 / (r * r), potential(r, 0.7) + 1.0 / r);
            assert!((a - want.0).abs() < 1e-12 * (1.0 + want.0.abs()), "r = {r}");
            assert!((b - want.1).abs() < 1e-12 * (1.0 + want.1.abs()), "r = {r}");
        }
        // the four-lane form is the scalar one, lane by lane, coincident pairs included
        for i in 0..40 {
            let r = [0.0, 1e-5, 0.031 * i as f64, 0.07 * i as f64];
            let hb = [0.9, 0.3, 0.5, 1.1];
            let rinv = r.map(|r| if r > 0.0 { 1.0 / r } else { 0.0 });
            let (f4, p4) = pair_correction4(
                F4::new(r),
                F4::new(rinv),
                0.7,
                1.0 / 0.7,
                F4::new(hb),
                F4::new(hb.map(|h| 1.0 / h)),
            );
            for l in 0..4 {
                let (f, p) =
                    pair_correction_recip(r[l], rinv[l], 0.7, 1.0 / 0.7, hb[l], 1.0 / hb[l]);
                assert_eq!((f4.to_array()[l], p4.to_array()[l]), (f, p), "r = {}", r[l]);
            }
        }
        let q = 1.5;
        let n = 10000;
        let mut m = 0.0;
        for k in 0..n {
            let s = (k as f64 + 0.5) * q / n as f64;
            m += 4.0 * crate::kernel::w(s, 1.0) * std::f64::consts::PI * s * s * q / n as f64;
        }
        assert!((m - dpsi(q) * q * q).abs() < 1e-6);
    }
}
