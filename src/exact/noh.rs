//! Noh's (1987) implosion, 3D spherical, γ-law gas, cold inflow at speed v₀ into the centre:
//! the shock moves out at v_s = (γ − 1) v₀ / 2; the shocked gas is at rest with
//! ρ/ρ₀ = ((γ + 1)/(γ − 1))³ and u = v₀²/2; the unshocked gas has ρ/ρ₀ = (1 + v₀ t / r)².

/// Shock radius at time t and the post-shock density in units of ρ₀.
pub fn shock(v0: f64, gamma: f64, t: f64) -> (f64, f64) {
    (
        0.5 * (gamma - 1.0) * v0 * t,
        ((gamma + 1.0) / (gamma - 1.0)).powi(3),
    )
}

/// Exact density (units of ρ₀) at radius r and time t.
pub fn density(v0: f64, gamma: f64, t: f64, r: f64) -> f64 {
    let (rs, rho2) = shock(v0, gamma, t);
    if r < rs {
        rho2
    } else {
        (1.0 + v0 * t / r).powi(2)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn jump_conserves_mass_flux() {
        // in the shock frame: ρ₁ (v₀ + v_s) = ρ₂ v_s at r = r_s
        let (g, t) = (5.0 / 3.0, 0.6);
        let (rs, rho2) = super::shock(1.0, g, t);
        let rho1 = super::density(1.0, g, t, rs * (1.0 + 1e-12));
        let vs = rs / t;
        assert!((rho1 * (1.0 + vs) / (rho2 * vs) - 1.0).abs() < 1e-9);
        assert_eq!(rho2, 64.0);
    }
}

/// How far a Noh run is from the exact solution at its time t (γ = 5/3, v₀ = 1, ρ₀ = 1).
#[derive(Clone, Copy, Debug)]
pub struct Errors {
    /// Shock radius over t/3: where the density falls half-way from its peak to the exact
    /// pre-shock value, from spherical shells of 0.02.
    pub shock: f64,
    /// Mean density on 0.3–0.75 of the exact shock radius over 64.
    pub plateau: f64,
    /// Density and u of the innermost shell (wall heating: u above ½, ρ below 64).
    pub rho_centre: f64,
    pub u_centre: f64,
    /// Mean u of the inflow ahead of the shock (1.4 r_s to 0.9 of the ball's edge), against
    /// the adiabatic u₀ (ρ/ρ₀)^{2/3} ≈ 10⁻⁵ v₀²: the viscosity's heating of a smooth flow.
    pub u_preshock: f64,
}

pub fn errors(st: &crate::state::State) -> Errors {
    let (gamma, v0) = (5.0 / 3.0, 1.0);
    let t = st.time;
    let (rs_exact, rho2) = shock(v0, gamma, t);
    let p = &st.parts;
    // shells out to the ball's edge, which has fallen to 1 − t
    let dr = 0.02;
    let nb = (((1.0 - v0 * t) / dr) as usize).max(2);
    let mut shells = vec![(0.0f64, 0.0f64, 0usize); nb];
    for i in 0..p.len() {
        let k = (p.pos[i].norm() / dr) as usize;
        if k < nb {
            shells[k].0 += st.rho_from_h(i);
            shells[k].1 += p.u.get(i).copied().unwrap_or(0.0);
            shells[k].2 += 1;
        }
    }
    let prof: Vec<(f64, f64, f64)> = shells
        .iter()
        .enumerate()
        .filter(|s| s.1.2 > 0)
        .map(|(k, s)| ((k as f64 + 0.5) * dr, s.0 / s.2 as f64, s.1 / s.2 as f64))
        .collect();
    let peak = prof.iter().map(|x| x.1).fold(0.0, f64::max);
    let kpeak = prof.iter().position(|x| x.1 == peak).unwrap_or(0);
    let half = 0.5 * (peak + density(v0, gamma, t, rs_exact * 1.0001));
    let rs = prof[kpeak..]
        .windows(2)
        .find(|w| w[0].1 >= half && w[1].1 < half)
        .map_or(f64::NAN, |w| {
            w[0].0 + (w[0].1 - half) / (w[0].1 - w[1].1) * (w[1].0 - w[0].0)
        });
    let plateau: Vec<f64> = prof
        .iter()
        .filter(|x| x.0 > 0.3 * rs_exact && x.0 < 0.75 * rs_exact)
        .map(|x| x.1)
        .collect();
    let (rho_centre, u_centre) = prof.first().map_or((f64::NAN, f64::NAN), |x| (x.1, x.2));
    let pre: Vec<f64> = prof
        .iter()
        .filter(|x| x.0 > 1.4 * rs_exact && x.0 < 0.9 * (1.0 - v0 * t))
        .map(|x| x.2)
        .collect();
    Errors {
        u_preshock: pre.iter().sum::<f64>() / pre.len() as f64,
        shock: rs / rs_exact,
        plateau: plateau.iter().sum::<f64>() / plateau.len().max(1) as f64 / rho2,
        rho_centre,
        u_centre,
    }
}
