//! The Cullen & Dehnen (2010) style viscosity switch, as Phantom uses it — physics.md
//! "Artificial viscosity and the switch"; Price et al. (2018) eqs. 44–48.
//!
//! The density pass gives each particle the source A = ξ max(−d(∇·v)/dt, 0), with d(∇·v)/dt
//! from ∇·a and the velocity gradient (hydro::density); after the EOS
//! α_loc = clamp(10 h² A / c_s², α_min, α_max) ([`alpha_loc_of`]). At the start of the next step
//! (Phantom's predictor, step_leapfrog's predict_sph) α jumps up to α_loc, or decays toward it
//! on τ = h / (avdecayconst c_s), integrated implicitly: α ← (α + dt α_loc/τ) / (1 + dt/τ)
//! ([`relaxed`]). Nothing here depends on how many particles move per step, so the same
//! form serves individual timesteps; and a second derivative evaluation within one step (after
//! a sink is made) leaves α alone.

/// Decay constant of α: Phantom's `avdecayconst`, 0.1.
pub const AVDECAY: f64 = 0.1;

/// One particle's α_loc from the switch's source (Phantom's get_alphaloc: α_min where c_s² is
/// not above round-off); the EOS pass computes it beside the pressure.
#[inline]
pub fn alpha_loc_of(src: f64, h: f64, cs: f64, alpha_min: f64, alpha_max: f64) -> f64 {
    let c2 = cs * cs;
    if h > 0.0 && c2 > f64::EPSILON {
        (10.0 * h * h * src / c2).clamp(alpha_min, alpha_max)
    } else {
        alpha_min
    }
}

/// One live particle's α toward its α_loc over a step dt: up at once, down on τ (the
/// predictor computes it beside the h prediction).
#[inline]
pub fn relaxed(alpha: f64, aloc: f64, cs: f64, h: f64, dt: f64, avdecay: f64) -> f64 {
    if alpha < aloc {
        aloc
    } else {
        let dt_tau = dt * avdecay * cs / h;
        (alpha + dt_tau * aloc) / (1.0 + dt_tau)
    }
}
