//! The Sedov–Taylor similarity solution's shock radius R(t) = ξ₀ (E t² / ρ₀)^{1/5} in 3D
//! (Sedov 1959). ξ₀ from the energy integral: 1.15167 for γ = 5/3 (the value Phantom's reference
//! uses), 1.03275 for γ = 7/5 (Kamm & Timmes 2007).

/// ξ₀ for the given γ (interpolated in 1/(γ−1) between the tabulated values).
pub fn xi0(gamma: f64) -> f64 {
    let (g1, x1) = (5.0 / 3.0, 1.15167);
    let (g2, x2) = (1.4, 1.03275);
    let t = |g: f64| 1.0 / (g - 1.0);
    x1 + (x2 - x1) * (t(gamma) - t(g1)) / (t(g2) - t(g1))
}

pub fn radius(e: f64, rho0: f64, t: f64, gamma: f64) -> f64 {
    xi0(gamma) * (e * t * t / rho0).powf(0.2)
}

#[cfg(test)]
mod tests {
    #[test]
    fn phantom_reference_radius() {
        assert!((super::radius(1.0, 1.0, 0.1, 5.0 / 3.0) - 0.45849).abs() < 1e-4);
    }
}
