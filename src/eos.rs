//! Equations of state: isothermal (ieos = 1), adiabatic (ieos = 2) and barotropic (ieos = 8) —
//! physics.md "Equation of state"; Phantom's eos.f90 / eos_barotropic.f90.

/// The barotropic piecewise polytrope: P/ρ = c_s² below ρ₁, then γ₁, γ₂, γ₃, γ₄ above the
/// thresholds ρ₁..ρ₄ (code units), with P/ρ continuous at every threshold.
#[derive(Clone, Debug, PartialEq)]
pub struct Barotropic {
    pub cs2: f64,
    pub rhocrit: [f64; 4],
    pub gamma: [f64; 4],
    /// P/ρ / c_s² at each threshold (fac₁ = 1, fac₂ = (ρ₂/ρ₁)^(γ₁−1), …): continuity.
    fac: [f64; 4],
}

impl Barotropic {
    pub fn new(cs2: f64, rhocrit: [f64; 4], gamma: [f64; 4]) -> Self {
        let mut fac = [1.0; 4];
        for i in 1..4 {
            fac[i] = fac[i - 1] * (rhocrit[i] / rhocrit[i - 1]).powf(gamma[i - 1] - 1.0);
        }
        Barotropic {
            cs2,
            rhocrit,
            gamma,
            fac,
        }
    }

    /// (P/ρ, γ of the range) at density ρ.
    #[inline]
    pub fn ponrho_gamma(&self, rho: f64) -> (f64, f64) {
        if rho < self.rhocrit[0] {
            return (self.cs2, 1.0);
        }
        // highest threshold below ρ
        let mut i = 0;
        while i < 3 && rho >= self.rhocrit[i + 1] {
            i += 1;
        }
        let g = self.gamma[i];
        (
            self.cs2 * self.fac[i] * (rho / self.rhocrit[i]).powf(g - 1.0),
            g,
        )
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Eos {
    /// P = c_s² ρ.
    Isothermal {
        cs2: f64,
    },
    /// P = (γ − 1) ρ u.
    Adiabatic {
        gamma: f64,
    },
    Barotropic(Barotropic),
}

impl Eos {
    /// Phantom's `ieos` number.
    pub fn ieos(&self) -> i32 {
        match self {
            Eos::Isothermal { .. } => 1,
            Eos::Adiabatic { .. } => 2,
            Eos::Barotropic(_) => 8,
        }
    }
    /// True when u is evolved (energy equation on).
    pub fn has_u(&self) -> bool {
        matches!(self, Eos::Adiabatic { .. })
    }
    /// γ as written in the dump header (1 for isothermal and barotropic, as Phantom).
    pub fn gamma(&self) -> f64 {
        match self {
            Eos::Adiabatic { gamma } => *gamma,
            _ => 1.0,
        }
    }
    /// c_s² of the isothermal part (`polyk`), 0 for adiabatic.
    pub fn polyk(&self) -> f64 {
        match self {
            Eos::Isothermal { cs2 } => *cs2,
            Eos::Barotropic(b) => b.cs2,
            Eos::Adiabatic { .. } => 0.0,
        }
    }
    /// Pressure and sound speed at density ρ and specific internal energy u.
    #[inline]
    pub fn pressure_cs(&self, rho: f64, u: f64) -> (f64, f64) {
        match self {
            Eos::Isothermal { cs2 } => (cs2 * rho, cs2.sqrt()),
            Eos::Adiabatic { gamma } => {
                let p = (gamma - 1.0) * rho * u.max(0.0);
                (p, (gamma * p / rho).sqrt())
            }
            Eos::Barotropic(b) => {
                let (ponrho, g) = b.ponrho_gamma(rho);
                (ponrho * rho, (g * ponrho).sqrt())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lab() -> Barotropic {
        Barotropic::new(2.0, [1e-13, 1e-10, 1e-3, 1e-1], [1.4, 1.1, 5.0 / 3.0, 1.1])
    }

    #[test]
    fn barotropic_p_over_rho_is_continuous() {
        let b = lab();
        for &rc in &b.rhocrit {
            let (lo, _) = b.ponrho_gamma(rc * (1.0 - 1e-12));
            let (hi, _) = b.ponrho_gamma(rc * (1.0 + 1e-12));
            assert!(((hi - lo) / lo).abs() < 1e-9, "jump at {rc}: {lo} {hi}");
        }
    }

    #[test]
    fn barotropic_exponents_in_each_range() {
        let b = lab();
        // d ln(P) / d ln(ρ) = γ of the range
        for (rho, g) in [
            (1e-15, 1.0),
            (1e-12, 1.4),
            (1e-6, 1.1),
            (1e-2, 5.0 / 3.0),
            (1.0, 1.1),
        ] {
            let (p1, _) = b.ponrho_gamma(rho);
            let (p2, gi) = b.ponrho_gamma(rho * 1.001);
            let slope = ((p2 * rho * 1.001) / (p1 * rho)).ln() / 1.001f64.ln();
            assert!((slope - g).abs() < 1e-9 && (gi - g).abs() < 1e-12);
        }
        let (p, cs) = Eos::Barotropic(b).pressure_cs(1e-15, 0.0);
        assert!((p - 2e-15).abs() < 1e-27 && (cs - 2f64.sqrt()).abs() < 1e-14);
    }

    #[test]
    fn adiabatic_sound_speed() {
        let (p, cs) = Eos::Adiabatic { gamma: 5.0 / 3.0 }.pressure_cs(1.0, 1.5);
        assert!((p - 1.0).abs() < 1e-14);
        assert!((cs - (5.0f64 / 3.0).sqrt()).abs() < 1e-14);
    }
}
