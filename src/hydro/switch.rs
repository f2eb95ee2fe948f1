//! The Cullen & Dehnen (2010) style viscosity switch, as Phantom uses it — physics.md
//! "Artificial viscosity and the switch"; Price et al. (2018) eqs. 44–48.
//!
//! ξ_a = max(−∇·v, 0)² / (max(−∇·v, 0)² + |∇×v|²), A_a = ξ_a max(−d(∇·v)/dt, 0),
//! α_loc = clamp(10 h² A / c_s², α_min, α_max); α jumps up to α_loc, or decays toward it on
//! τ = h / (0.1 c_s), integrated implicitly: α ← (α + dt α_loc/τ) / (1 + dt/τ).
//! d(∇·v)/dt is the finite difference of ∇·v between steps (Cullen & Dehnen 2010 §3).

use crate::particles::{Particles, V3};
use rayon::prelude::*;

/// Decay constant of α (Phantom's fixed 0.1).
pub const AVDECAY: f64 = 0.1;

/// Update every live particle's α from the new ∇·v, the previous one and the step dt.
#[allow(clippy::too_many_arguments)]
pub fn update_alpha(
    p: &mut Particles,
    divv: &[f64],
    divv_prev: &[f64],
    curlv: &[V3],
    cs: &[f64],
    dt: f64,
    alpha_min: f64,
    alpha_max: f64,
) {
    let h = &p.h;
    p.alpha.par_iter_mut().enumerate().for_each(|(i, alpha)| {
        if h[i] <= 0.0 {
            return;
        }
        let ddivdt = if dt > 0.0 {
            (divv[i] - divv_prev[i]) / dt
        } else {
            0.0
        };
        let conv = (-divv[i]).max(0.0);
        let c2 = curlv[i].norm_squared();
        let xi = if conv == 0.0 && c2 == 0.0 {
            1.0
        } else {
            conv * conv / (conv * conv + c2)
        };
        let a = xi * (-ddivdt).max(0.0);
        let c = cs[i];
        let aloc = if a <= 0.0 {
            alpha_min
        } else if c <= 0.0 {
            alpha_max
        } else {
            (10.0 * h[i] * h[i] * a / (c * c)).clamp(alpha_min, alpha_max)
        };
        if aloc > *alpha {
            *alpha = aloc;
        } else if c > 0.0 {
            let dt_tau = dt * AVDECAY * c / h[i];
            *alpha = (*alpha + dt_tau * aloc) / (1.0 + dt_tau);
        }
    });
}
