//! Equations of state: isothermal (ieos = 1), adiabatic (ieos = 2) and barotropic (ieos = 8) —
//! physics.md "Equation of state"; Phantom's eos.f90 / eos_barotropic.f90.

use crate::error::{Error, Result};
use crate::params::Params;
use crate::state::State;

/// The barotropic piecewise polytrope: P/ρ = c_s² below ρ₁, then γ₁, γ₂, γ₃, γ₄ above the
/// thresholds ρ₁..ρ₄ (code units), with P/ρ continuous at every threshold; optionally a warm
/// medium below ρ₀ ([`WarmMedium`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Barotropic {
    pub cs2: f64,
    pub rhocrit: [f64; 4],
    pub gamma: [f64; 4],
    /// P/ρ / c_s² at each threshold (fac₁ = 1, fac₂ = (ρ₂/ρ₁)^(γ₁−1), …): continuity.
    fac: [f64; 4],
    pub warm: Option<WarmMedium>,
}

/// Phantom's warm medium (eos_barotropic.f90, rhocrit0 > 0 with polyk2 > 0): P/ρ = polyk2
/// below ρ_T = ρ₀ (1 − drhocrit), log-linear in ρ from polyk2 at ρ_T to c_s² at ρ₀ (so P/ρ is
/// continuous at both), γ = 1 throughout; c_s² from ρ₀ to ρ₁ as without it.
#[derive(Clone, Debug, PartialEq)]
pub struct WarmMedium {
    pub polyk2: f64,
    pub rho0: f64,
    pub rho_t: f64,
    /// d ln(P/ρ) / d ln ρ between ρ_T and ρ₀.
    slope: f64,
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
            warm: None,
        }
    }

    /// With Phantom's warm medium below `rho0` (code units), P/ρ = `polyk2` below
    /// ρ₀ (1 − `drhocrit`). `drhocrit` = 0 puts the step at ρ₀ itself.
    pub fn with_warm_medium(mut self, polyk2: f64, rho0: f64, drhocrit: f64) -> Self {
        let rho_t = rho0 * (1.0 - drhocrit);
        self.warm = Some(WarmMedium {
            polyk2,
            rho0,
            rho_t,
            // (no log-linear range when drhocrit = 0: ρ < ρ₀ = ρ_T takes polyk2)
            slope: if rho_t < rho0 {
                (self.cs2 / polyk2).ln() / (rho0 / rho_t).ln()
            } else {
                0.0
            },
        });
        self
    }

    /// (P/ρ, γ of the range) at density ρ.
    #[inline]
    pub fn ponrho_gamma(&self, rho: f64) -> (f64, f64) {
        if let Some(w) = &self.warm
            && rho < w.rho0
        {
            if rho < w.rho_t {
                return (w.polyk2, 1.0);
            }
            // log10(P/ρ) linear in log10 ρ between (ρ_T, polyk2) and (ρ₀, c_s²)
            return (w.polyk2 * (rho / w.rho_t).powf(w.slope), 1.0);
        }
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
    /// [`Eos::pressure_cs`] over slices (u: None counts as 0), the EOS chosen once rather than
    /// per particle, so that the isothermal and adiabatic loops vectorise (the same operations
    /// per particle: the same bits).
    pub fn pressure_cs_into(&self, rho: &[f64], u: Option<&[f64]>, p: &mut [f64], cs: &mut [f64]) {
        let n = rho.len();
        let (p, cs) = (&mut p[..n], &mut cs[..n]);
        match (self, u) {
            (Eos::Isothermal { cs2 }, _) => {
                let c = cs2.sqrt();
                for j in 0..n {
                    p[j] = cs2 * rho[j];
                    cs[j] = c;
                }
            }
            (Eos::Adiabatic { .. }, Some(u)) => {
                let u = &u[..n];
                for j in 0..n {
                    (p[j], cs[j]) = self.pressure_cs(rho[j], u[j]);
                }
            }
            _ => {
                for j in 0..n {
                    (p[j], cs[j]) = self.pressure_cs(rho[j], u.map_or(0.0, |u| u[j]));
                }
            }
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

/// Replace the header EOS by the one the `.in` asks for (Phantom takes ieos from the `.in`).
pub fn eos_from_params(st: &State, p: &Params, header_gamma: f64) -> Result<Eos> {
    let polyk = st.eos.polyk();
    Ok(match p.ieos {
        1 => Eos::Isothermal { cs2: polyk },
        2 => {
            if st.parts.u.len() != st.parts.len() {
                return Err(Error::Input(
                    "ieos = 2 (adiabatic) but the dump has no 'u' array".into(),
                ));
            }
            Eos::Adiabatic {
                gamma: header_gamma,
            }
        }
        8 => {
            let ud = st.units.unit_density();
            let rc = [
                p.rhocrit1 / ud,
                p.rhocrit2 / ud,
                p.rhocrit3 / ud,
                p.rhocrit4 / ud,
            ];
            let b = Barotropic::new(polyk, rc, p.gammas());
            // Phantom's warm medium below rhocrit0 needs its P/ρ, polyk2 (from the dump);
            // without one, rhocrit0 is reset to 0 (with a warning: [`warm_medium_note`])
            Eos::Barotropic(if p.rhocrit0 > 0.0 && st.polyk2 > 0.0 {
                b.with_warm_medium(st.polyk2, p.rhocrit0 / ud, p.drhocrit)
            } else {
                b
            })
        }
        k => return Err(Error::Input(format!("ieos = {k} is not supported"))),
    })
}

/// What Phantom warns of for ieos = 8 with rhocrit0 > 0 but no warm medium in the dump
/// (polyk2 = 0): the transition is dropped, as Phantom's init_eos_barotropic does.
pub fn warm_medium_note(st: &State, p: &Params) -> Option<String> {
    (p.ieos == 8 && p.rhocrit0 > 0.0 && st.polyk2 <= 0.0).then(|| {
        format!(
            "warning: rhocrit0 = {:.3e} g/cm^3 defines a warm medium but the dump has none (polyk2 = 0); as Phantom, rhocrit0 is reset to 0 (isothermal below rhocrit1)",
            p.rhocrit0
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lab() -> Barotropic {
        Barotropic::new(2.0, [1e-13, 1e-10, 1e-3, 1e-1], [1.4, 1.1, 5.0 / 3.0, 1.1])
    }

    /// Phantom's warm medium (eos_barotropic.f90): each branch against its formula, P/ρ
    /// continuous at ρ_T and ρ₀, and the rest of the polytrope unchanged.
    #[test]
    fn barotropic_warm_medium_branches_and_joins() {
        let (polyk2, rho0, drho) = (50.0, 1e-18, 0.5);
        let w = lab().with_warm_medium(polyk2, rho0, drho);
        let rho_t = rho0 * (1.0 - drho);
        // below ρ_T: P/ρ = polyk2, isothermal
        for rho in [1e-25, 1e-20, 0.999 * rho_t] {
            assert_eq!(w.ponrho_gamma(rho), (polyk2, 1.0));
        }
        // between: Phantom's 10^(log polyk2 + slope (log ρ_T − log ρ)),
        // slope = (log polyk − log polyk2) / (log ρ_T − log ρ₀)
        let slope = (2.0f64.log10() - polyk2.log10()) / (rho_t.log10() - rho0.log10());
        for f in [0.55, 0.7, 0.9, 0.99] {
            let rho = f * rho0;
            let want = 10f64.powf(polyk2.log10() + slope * (rho_t.log10() - rho.log10()));
            let (got, g) = w.ponrho_gamma(rho);
            assert!(
                ((got - want) / want).abs() < 1e-12,
                "{rho}: {got} against {want}"
            );
            assert_eq!(g, 1.0);
        }
        // the joins
        for (at, want) in [(rho_t, polyk2), (rho0, 2.0)] {
            let lo = w.ponrho_gamma(at * (1.0 - 1e-12)).0;
            let hi = w.ponrho_gamma(at * (1.0 + 1e-12)).0;
            assert!(((lo - want) / want).abs() < 1e-9 && ((hi - want) / want).abs() < 1e-9);
        }
        // from ρ₀ on, the polytrope without the warm medium
        for rho in [2e-18, 1e-14, 1e-12, 1e-6, 1.0] {
            assert_eq!(w.ponrho_gamma(rho), lab().ponrho_gamma(rho));
        }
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
