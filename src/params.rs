//! Runtime parameters: Phantom's `.in` keys with Phantom's defaults (one table, params/keys.rs),
//! validation, and the `.in` reader (phantom-formats.md §6).

mod keys;
pub use keys::{KEYS, KeyInfo, Owner, Params};

use crate::error::{Error, Result};
use crate::io::infile;
use std::path::Path;

/// The default timestep floor as a fraction of dtmax: far below any physical step of the
/// scenes here (the collapse to 10³ ρ_crit reaches ~10⁻³ dtmax), far above a run that crawls.
pub const DTMIN_FRACTION: f64 = 1e-8;
const TOL_ENERGY: f64 = 1e-2;
const TOL_MOMENTUM: f64 = 1e-4;
/// The default of `ind_tol_energy`: four times the global step's per-step tolerance
/// (step::ENERGY_TOL_PER_STEP), here per particle and without the cancellation between
/// particles the global sum allows; README "Individual timesteps" has error against run time.
const IND_TOL_ENERGY: f64 = 4e-5;

impl Params {
    /// The viscosity switch evolves a per-particle α (only when α_max > α_min).
    pub fn switch_on(&self) -> bool {
        self.alphamax > self.alpha
    }

    /// The timestep floor in force.
    pub fn dt_floor(&self) -> f64 {
        if self.dtmin > 0.0 {
            self.dtmin
        } else {
            DTMIN_FRACTION * self.dtmax
        }
    }
}

/// What the `.in` writer needs to know about the run to pick its sections (as Phantom's writer
/// depends on the build and the EOS).
#[derive(Clone, Copy, Debug, Default)]
pub struct InLayout {
    pub gravity: bool,
    pub sinks_section: bool,
}

/// Keys Phantom knows that `sph` reads but need not act on at the value given: each with the
/// test of its value (Err: what it would need that sph does not do). A key that would change
/// the run is refused with the line it is on, never silently ignored.
fn inert_key(key: &str, v: &str) -> Option<std::result::Result<(), String>> {
    let at_most = |lim: f64| infile::real(v).is_some_and(|x| x <= lim);
    let unsupported = |what: &str, harmless: &str| {
        Err(format!(
            "'{key}' = {v}: {what} is not supported by sph (only {harmless})"
        ))
    };
    Some(match key {
        // physical viscosity's parameters: irealvisc = 0 is enforced, which makes them inert
        // cooling's: icooling = 0 is enforced
        "C_cool" => Ok(()),
        // dynamic dtmax's bounds, inert while dtmax_dratio = 0
        "dtmax_max" | "dtmax_min" => Ok(()),
        "dtmax_dratio" if at_most(0.0) => Ok(()),
        "dtmax_dratio" => unsupported("changing dtmax with the density", "0"),
        "Tfloor" if at_most(0.0) => Ok(()),
        "Tfloor" => unsupported("a temperature floor", "0"),
        _ => return None,
    })
}

impl Params {
    /// Set one key from its text value. `Ok(false)` means the key is unknown.
    fn set(&mut self, key: &str, v: &str) -> std::result::Result<bool, String> {
        if let Some(r) = self.set_key(key, v) {
            return r.map(|()| true);
        }
        match inert_key(key, v) {
            Some(r) => r.map(|()| true),
            None => Ok(false),
        }
    }

    /// Read a `.in` file: unknown keys and malformed values are errors naming file and line.
    pub fn read(path: &Path) -> Result<Params> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Params> {
        let entries = infile::parse(text).map_err(|(l, m)| Error::parse(path, l, m))?;
        let mut p = Params::default();
        let mut seen = std::collections::HashSet::new();
        for e in &entries {
            match p.set(&e.key, &e.value) {
                Ok(true) => {}
                Ok(false) => {
                    return Err(Error::parse(
                        path,
                        e.line,
                        format!("unknown key '{}'", e.key),
                    ));
                }
                Err(m) => return Err(Error::parse(path, e.line, m)),
            }
            seen.insert(e.key.clone());
        }
        for req in ["dumpfile", "tmax", "dtmax"] {
            if !seen.contains(req) {
                return Err(Error::Input(format!(
                    "{}: missing required key '{req}'",
                    path.display()
                )));
            }
        }
        p.validate().map_err(|m| {
            match entries
                .iter()
                .find(|e| m.starts_with(&format!("'{}'", e.key)))
            {
                Some(e) => Error::parse(path, e.line, m),
                // the value is a default: say so instead of pointing at a line
                None => Error::Input(format!(
                    "{}: {m} (the key is not in the file: Phantom's default)",
                    path.display()
                )),
            }
        })?;
        Ok(p)
    }

    /// Values that cannot give a correct run are refused, naming the key.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let pos = |k: &str, x: f64| {
            if x > 0.0 {
                Ok(())
            } else {
                Err(format!("'{k}' must be > 0, found {x}"))
            }
        };
        pos("dtmax", self.dtmax)?;
        pos("C_cour", self.c_cour)?;
        pos("C_force", self.c_force)?;
        pos("tolh", self.tolh)?;
        pos("avdecayconst", self.avdecayconst)?;
        for (k, x) in [
            ("dtmin", self.dtmin),
            ("tol_energy", self.tol_energy),
            ("tol_momentum", self.tol_momentum),
        ] {
            if !(x >= 0.0 && x.is_finite()) {
                return Err(format!("'{k}' must be a number >= 0, found {x}"));
            }
        }
        if self.dtmin >= self.dtmax {
            return Err(format!(
                "'dtmin' = {} must be below dtmax = {}",
                self.dtmin, self.dtmax
            ));
        }
        if self.tmax < 0.0 {
            return Err(format!("'tmax' must be >= 0, found {}", self.tmax));
        }
        if !(1.0..=5.0).contains(&self.hfact) {
            return Err(format!("'hfact' must be in 1..5, found {}", self.hfact));
        }
        if self.nfulldump < 1 {
            return Err(format!(
                "'nfulldump' must be >= 1, found {}",
                self.nfulldump
            ));
        }
        if !(0.0..=10.0).contains(&self.alphamax) || self.alpha < 0.0 || self.alpha > self.alphamax
        {
            return Err(format!(
                "'alpha' must be in 0..alphamax (alpha = {}, alphamax = {})",
                self.alpha, self.alphamax
            ));
        }
        if ![1, 2, 8].contains(&self.ieos) {
            return Err(format!(
                "'ieos' = {} is not supported (1 = isothermal, 2 = adiabatic, 8 = barotropic)",
                self.ieos
            ));
        }
        if self.ieos == 8 {
            let r = self.rhocrit();
            if !(r[0] < r[1] && r[1] < r[2] && r[2] < r[3] && r[3] < r[4]) || r[0] < 0.0 {
                return Err(format!(
                    "'rhocrit0'..'rhocrit4' must rise (0 <= rhocrit0 < rhocrit1 < ... < rhocrit4), found {r:?}"
                ));
            }
            if !(0.0..1.0).contains(&self.drhocrit) {
                return Err(format!(
                    "'drhocrit' must be in 0..1, found {}",
                    self.drhocrit
                ));
            }
        }
        for (k, v) in [
            ("icooling", self.icooling),
            ("iexternalforce", self.iexternalforce),
            ("irealvisc", self.irealvisc),
        ] {
            if v != 0 {
                return Err(format!("'{k}' = {v} is not supported by sph (only 0)"));
            }
        }
        if self.ipdv_heating != 1 || self.ishock_heating != 1 {
            return Err("'ipdv_heating' and 'ishock_heating' must be 1".into());
        }
        for (k, v, what) in [
            ("r_merge_uncond", self.r_merge_uncond, "merging sinks"),
            ("r_merge_cond", self.r_merge_cond, "merging sinks"),
            (
                "isink_potential",
                self.isink_potential as f64,
                "a sink potential other than 1/r",
            ),
        ] {
            if v != 0.0 {
                return Err(format!(
                    "'{k}' = {v}: {what} is not supported by sph (only 0)"
                ));
            }
        }
        for (k, v, what) in [
            ("track_lum", self.track_lum, "writing du/dt to dumps"),
            ("gw", self.gw, "gravitational-wave strain"),
        ] {
            if v {
                return Err(format!(
                    "'{k}' = T: {what} is not supported by sph (only F)"
                ));
            }
        }
        for (k, v) in [("twallmax", self.twallmax), ("dtwallmax", self.dtwallmax)] {
            if v.is_nan() || v < 0.0 {
                return Err(format!("'{k}' must be >= 0, found {v}"));
            }
        }
        if self.rkill > 0.0 {
            return Err(format!(
                "'rkill' = {} is not supported by sph (only -1)",
                self.rkill
            ));
        }
        Ok(())
    }
}

impl Params {
    /// The run parameters a dump's header carries (Phantom writes them there too).
    pub fn header_params(&self) -> crate::io::snapshot::HeaderParams {
        crate::io::snapshot::HeaderParams {
            dtmax: self.dtmax,
            tolh: self.tolh,
            c_cour: self.c_cour,
            c_force: self.c_force,
            alpha: self.alpha,
            alphau: self.alphau,
            curlv: self.curlv,
            switch: self.switch_on(),
        }
    }
}

/// dd/mm/yyyy hh:mm:ss.s in UTC, as Phantom stamps its files.
pub fn timestamp() -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0);
    let days = (now / 86400.0).floor() as i64;
    let secs = now - days as f64 * 86400.0;
    // civil-from-days (Howard Hinnant's algorithm)
    let z = days + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    let hh = (secs / 3600.0).floor();
    let mm = ((secs - hh * 3600.0) / 60.0).floor();
    let ss = secs - hh * 3600.0 - mm * 60.0;
    format!(
        "{d:02}/{m:02}/{y:04} {:02}:{:02}:{:04.1}",
        hh as i64,
        mm as i64,
        ss.min(59.9)
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn roundtrip_and_errors() {
        let p = Params {
            ieos: 8,
            rhocrit0: 0.0,
            rhocrit1: 1e-13,
            ..Params::default()
        };
        let text = p.to_in_string(
            InLayout {
                gravity: true,
                sinks_section: true,
            },
            "01/01/2026 00:00:00.0",
        );
        let q = Params::parse(&text, Path::new("x.in")).unwrap();
        assert_eq!(p.ieos, q.ieos);
        assert_eq!(p.rhocrit(), q.rhocrit());
        let bad = text.replace("     nmax =", "     foo =");
        let e = Params::parse(&bad, Path::new("iso.in"))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("iso.in:") && e.contains("unknown key 'foo'"),
            "{e}"
        );
        let bad: String = text
            .lines()
            .map(|l| {
                if l.trim_start().starts_with("tmax =") {
                    "tmax = abc".to_string()
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let e = Params::parse(&bad, Path::new("iso.in"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("'tmax' expects a real number"), "{e}");
    }
}
