//! Physical constants (cgs, Phantom's values) and the code-unit system.
//!
//! Phantom stores everything in code units with `udist`, `umass`, `utime` in the dump header;
//! star-formation scenes fix `utime` by G = 1 (phantom-formats.md §3).

/// Gravitational constant [cm³ g⁻¹ s⁻²] (Phantom's physcon value).
pub const GG: f64 = 6.672041e-8;
pub const SOLARM: f64 = 1.9891e33;
pub const PC: f64 = 3.086e18;
pub const AU: f64 = 1.496e13;
pub const YEAR: f64 = 3.1556926e7;
pub const KBOLTZ: f64 = 1.38066e-16;
pub const MASS_PROTON: f64 = 1.67262158e-24;
/// Atomic mass unit as Phantom uses it for c_s² = kT/(μ m_u).
pub const ATOMIC_MASS_UNIT: f64 = 1.660538782e-24;
/// π as Phantom writes it in umagfd (ten digits, not f64::consts::PI: the header must match).
#[allow(clippy::approx_constant)]
const PI_PHANTOM: f64 = 3.1415926536;

/// The unit system of a run: cgs values of one code unit of length, mass and time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Units {
    pub udist: f64,
    pub umass: f64,
    pub utime: f64,
}

impl Units {
    /// Dimensionless units (udist = umass = utime = 1), as Phantom's shock and Sedov setups use.
    pub fn unity() -> Self {
        Units {
            udist: 1.0,
            umass: 1.0,
            utime: 1.0,
        }
    }
    /// Units with G = 1: utime = √(udist³ / (G umass)).
    pub fn with_g_one(udist: f64, umass: f64) -> Self {
        Units {
            udist,
            umass,
            utime: (udist.powi(3) / (GG * umass)).sqrt(),
        }
    }
    /// The magnetic-field unit Phantom writes even without MHD.
    pub fn umagfd(&self) -> f64 {
        self.umass / (self.utime * (self.umass * self.udist / (4.0 * PI_PHANTOM)).sqrt())
    }
    pub fn unit_density(&self) -> f64 {
        self.umass / self.udist.powi(3)
    }
    pub fn unit_velocity(&self) -> f64 {
        self.udist / self.utime
    }
    pub fn unit_ergg(&self) -> f64 {
        self.unit_velocity().powi(2)
    }
    /// G in code units (1 for star-formation scenes; whatever it is for unit-free ones).
    pub fn g_code(&self) -> f64 {
        GG * self.umass * self.utime.powi(2) / self.udist.powi(3)
    }
}

/// Isothermal sound speed squared in code units for temperature T and mean molecular weight μ.
pub fn cs2_code(t_kelvin: f64, mu: f64, units: &Units) -> f64 {
    KBOLTZ * t_kelvin / (mu * ATOMIC_MASS_UNIT) / units.unit_ergg()
}

/// The temperature [K] of an isothermal sound speed squared in code units (the inverse of
/// [`cs2_code`]).
pub fn temperature_of_cs2(cs2: f64, mu: f64, units: &Units) -> f64 {
    cs2 * units.unit_ergg() * mu * ATOMIC_MASS_UNIT / KBOLTZ
}

/// The isothermal sound speed [cm/s] at temperature T [K] and mean molecular weight μ.
pub fn sound_speed_cgs(t_kelvin: f64, mu: f64) -> f64 {
    (KBOLTZ * t_kelvin / (mu * ATOMIC_MASS_UNIT)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn au_msun_units_match_phantom() {
        let u = Units::with_g_one(AU, SOLARM);
        assert!((u.utime / 5.022728790082334e6 - 1.0).abs() < 1e-12);
        assert!((u.umagfd() / 8138.187949213826 - 1.0).abs() < 1e-10);
        assert!((u.g_code() - 1.0).abs() < 1e-12);
    }
    #[test]
    fn cluster_units_match_phantom() {
        let u = Units::with_g_one(3.086e17, SOLARM);
        assert!((u.utime / 14881140623620.354 - 1.0).abs() < 1e-12);
        assert!((u.umagfd() / 1.9124894986355424e-05 - 1.0).abs() < 1e-10);
    }
}
