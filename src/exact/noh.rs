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
