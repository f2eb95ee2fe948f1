//! Runtime parameters: Phantom's `.in` keys with Phantom's defaults, validation, and the `.in`
//! reader and writer (phantom-formats.md §6).

use crate::error::{Error, Result};
use crate::io::infile::{self, int_line, logical_line, real_line, string_line, time_line};
use std::path::Path;

#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub logfile: String,
    pub dumpfile: String,
    pub tmax: f64,
    pub dtmax: f64,
    pub nmax: i64,
    /// Stop when the densest particle reaches this density [g cm⁻³] (0 = never).
    pub rhofinal_cgs: f64,
    pub nout: i64,
    /// Stop after this many full dumps in one run (≤ 0 = no limit).
    pub nmaxdumps: i64,
    /// Wall-time limit [s] (0 = none): the run stops at the last full dump that fits.
    pub twallmax: f64,
    pub nfulldump: i64,
    pub iverbose: i64,
    /// Most wall time between two dumps [s] (0 = no limit): a longer stretch ends with a
    /// restart dump.
    pub dtwallmax: f64,
    pub c_cour: f64,
    pub c_force: f64,
    pub tolv: f64,
    pub tree_accuracy: f64,
    pub hfact: f64,
    pub tolh: f64,
    pub alpha: f64,
    pub alphamax: f64,
    pub beta: f64,
    /// Decay constant of the switch's α (τ = h / (avdecayconst c_s)); Phantom's fixed 0.1,
    /// read from older Phantom `.in` files.
    pub avdecayconst: f64,
    pub alphau: f64,
    pub ieos: i64,
    pub mu: f64,
    pub drhocrit: f64,
    /// rhocrit0..4 [g cm⁻³]
    pub rhocrit: [f64; 5],
    /// gamma1..4
    pub gammas: [f64; 4],
    pub ipdv_heating: i64,
    pub ishock_heating: i64,
    pub icooling: i64,
    pub isink_potential: i64,
    pub icreate_sinks: i64,
    pub rho_crit_cgs: f64,
    pub r_crit: f64,
    pub h_acc: f64,
    pub h_soft_sinkgas: f64,
    pub h_soft_sinksink: f64,
    pub f_acc: f64,
    pub r_merge_uncond: f64,
    pub r_merge_cond: f64,
    pub iexternalforce: i64,
    pub irealvisc: i64,
    pub shearparam: f64,
    pub bulkvisc: f64,
    pub rkill: f64,
    pub curlv: bool,
    pub track_lum: bool,
    pub calc_erot: bool,
    pub gw: bool,
    /// SPH kernel (sph's own key; written only when not the default cubic).
    pub kernel: crate::kernel::KernelKind,
    /// Self-gravity on or off regardless of the dump (sph's own key `selfgravity`; absent =
    /// as the dump says: on for Phantom dumps whose file id has `+grav`).
    pub selfgravity: Option<bool>,
    /// Timestep floor (sph's own key `dtmin`; 0 = [`DTMIN_FRACTION`] × dtmax): a step below it
    /// stops the run with the particle and criterion that set it.
    pub dtmin: f64,
    /// Conservation watch (sph's own keys): warn when the total energy of an adiabatic run
    /// drifts by more than `tol_energy` of its initial value, or the linear momentum by more
    /// than `tol_momentum` of Σ m|v|.
    pub tol_energy: f64,
    pub tol_momentum: f64,
    /// The viscosity acts on velocities reconstructed to each pair's midpoint (sph's own key
    /// `av_reconstruct`; off = Phantom's form): no viscous heating in smooth converging flow.
    pub av_reconstruct: bool,
}

/// The default timestep floor as a fraction of dtmax: far below any physical step of the
/// scenes here (the collapse to 10³ ρ_crit reaches ~10⁻³ dtmax), far above a run that crawls.
pub const DTMIN_FRACTION: f64 = 1e-8;
const TOL_ENERGY: f64 = 1e-2;
const TOL_MOMENTUM: f64 = 1e-4;

impl Params {
    /// The timestep floor in force.
    pub fn dt_floor(&self) -> f64 {
        if self.dtmin > 0.0 {
            self.dtmin
        } else {
            DTMIN_FRACTION * self.dtmax
        }
    }
}

impl Default for Params {
    fn default() -> Self {
        Params {
            logfile: "sph01.log".into(),
            dumpfile: "sph_00000.tmp".into(),
            tmax: 10.0,
            dtmax: 1.0,
            nmax: -1,
            rhofinal_cgs: 0.0,
            nout: -1,
            nmaxdumps: -1,
            twallmax: 0.0,
            nfulldump: 10,
            iverbose: 0,
            dtwallmax: 24.0 * 3600.0,
            c_cour: 0.3,
            c_force: 0.25,
            tolv: 1e-2,
            tree_accuracy: 0.5,
            hfact: 1.2,
            tolh: 1e-4,
            alpha: 0.0,
            alphamax: 1.0,
            beta: 2.0,
            avdecayconst: crate::hydro::switch::AVDECAY,
            alphau: 1.0,
            ieos: 2,
            mu: 2.381,
            drhocrit: 0.5,
            rhocrit: [1e-18, 1e-14, 1e-10, 1e-3, 1e-1],
            gammas: [1.4, 1.1, 5.0 / 3.0, 1.1],
            ipdv_heating: 1,
            ishock_heating: 1,
            icooling: 0,
            isink_potential: 0,
            icreate_sinks: 0,
            rho_crit_cgs: 1e-10,
            r_crit: 5e-3,
            h_acc: 1e-3,
            h_soft_sinkgas: 0.0,
            h_soft_sinksink: 0.0,
            f_acc: 0.8,
            r_merge_uncond: 0.0,
            r_merge_cond: 0.0,
            iexternalforce: 0,
            irealvisc: 0,
            shearparam: 0.1,
            bulkvisc: 0.0,
            rkill: -1.0,
            curlv: false,
            track_lum: false,
            calc_erot: false,
            gw: false,
            kernel: crate::kernel::KernelKind::Cubic,
            selfgravity: None,
            dtmin: 0.0,
            tol_energy: TOL_ENERGY,
            tol_momentum: TOL_MOMENTUM,
            av_reconstruct: false,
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
        let real = |v: &str| {
            infile::real(v).ok_or_else(|| format!("'{key}' expects a real number, found '{v}'"))
        };
        let int = |v: &str| {
            infile::int(v).ok_or_else(|| format!("'{key}' expects an integer, found '{v}'"))
        };
        let logical = |v: &str| {
            infile::logical(v).ok_or_else(|| format!("'{key}' expects T or F, found '{v}'"))
        };
        let time = |v: &str| {
            infile::time_value(v).ok_or_else(|| format!("'{key}' expects hhh:mm, found '{v}'"))
        };
        match key {
            "logfile" => self.logfile = v.to_string(),
            "dumpfile" => self.dumpfile = v.to_string(),
            "tmax" => self.tmax = real(v)?,
            "dtmax" => self.dtmax = real(v)?,
            "nmax" => self.nmax = int(v)?,
            "nout" => self.nout = int(v)?,
            "twallmax" => self.twallmax = time(v)?,
            "nfulldump" => self.nfulldump = int(v)?,
            "iverbose" => self.iverbose = int(v)?,
            "dtwallmax" => self.dtwallmax = time(v)?,
            "C_cour" => self.c_cour = real(v)?,
            "C_force" => self.c_force = real(v)?,
            "tolv" => self.tolv = real(v)?,
            "tree_accuracy" => self.tree_accuracy = real(v)?,
            "hfact" => self.hfact = real(v)?,
            "tolh" => self.tolh = real(v)?,
            "alpha" => self.alpha = real(v)?,
            "alphamax" => self.alphamax = real(v)?,
            "beta" => self.beta = real(v)?,
            "avdecayconst" => self.avdecayconst = real(v)?,
            "alphau" => self.alphau = real(v)?,
            "ieos" => self.ieos = int(v)?,
            "mu" => self.mu = real(v)?,
            "drhocrit" => self.drhocrit = real(v)?,
            "rhocrit0" => self.rhocrit[0] = real(v)?,
            "rhocrit1" => self.rhocrit[1] = real(v)?,
            "rhocrit2" => self.rhocrit[2] = real(v)?,
            "rhocrit3" => self.rhocrit[3] = real(v)?,
            "rhocrit4" => self.rhocrit[4] = real(v)?,
            "gamma1" => self.gammas[0] = real(v)?,
            "gamma2" => self.gammas[1] = real(v)?,
            "gamma3" => self.gammas[2] = real(v)?,
            "gamma4" => self.gammas[3] = real(v)?,
            "ipdv_heating" => self.ipdv_heating = int(v)?,
            "ishock_heating" => self.ishock_heating = int(v)?,
            "icooling" => self.icooling = int(v)?,
            "icreate_sinks" => self.icreate_sinks = int(v)?,
            "isink_potential" => self.isink_potential = int(v)?,
            "r_merge_uncond" => self.r_merge_uncond = real(v)?,
            "r_merge_cond" => self.r_merge_cond = real(v)?,
            "track_lum" => self.track_lum = logical(v)?,
            "gw" => self.gw = logical(v)?,
            "shearparam" => self.shearparam = real(v)?,
            "bulkvisc" => self.bulkvisc = real(v)?,
            "nmaxdumps" => self.nmaxdumps = int(v)?,
            "rho_crit_cgs" => self.rho_crit_cgs = real(v)?,
            "r_crit" => self.r_crit = real(v)?,
            "h_acc" => self.h_acc = real(v)?,
            "h_soft_sinkgas" => self.h_soft_sinkgas = real(v)?,
            "h_soft_sinksink" => self.h_soft_sinksink = real(v)?,
            "f_acc" => self.f_acc = real(v)?,
            "iexternalforce" => self.iexternalforce = int(v)?,
            "irealvisc" => self.irealvisc = int(v)?,
            "rkill" => self.rkill = real(v)?,
            "curlv" => self.curlv = logical(v)?,
            "calc_erot" => self.calc_erot = logical(v)?,
            "selfgravity" => self.selfgravity = Some(logical(v)?),
            "rhofinal_cgs" => self.rhofinal_cgs = real(v)?,
            "dtmin" => self.dtmin = real(v)?,
            "tol_energy" => self.tol_energy = real(v)?,
            "tol_momentum" => self.tol_momentum = real(v)?,
            "av_reconstruct" => self.av_reconstruct = logical(v)?,
            "kernel" => {
                self.kernel = crate::kernel::KernelKind::parse(v)
                    .ok_or_else(|| format!("'kernel' expects cubic or quintic, found '{v}'"))?
            }
            k => match inert_key(k, v) {
                Some(ok) => ok?,
                None => return Ok(false),
            },
        }
        Ok(true)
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
            let r = &self.rhocrit;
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

    /// The `.in` text in Phantom's layout.
    pub fn to_in_string(&self, layout: InLayout, when: &str) -> String {
        let mut s = String::new();
        s += &format!("# Runtime options file for Phantom, written {when}\n");
        s += "# Options not present assume their default values\n";
        s += "# This file is updated automatically after a full dump\n";
        s += "\n# job name\n";
        s += &string_line("logfile", &self.logfile, "file to which output is directed");
        s += &string_line("dumpfile", &self.dumpfile, "dump file to start from");
        s += "\n# options controlling run time and input/output\n";
        s += &real_line("tmax", self.tmax, "end time");
        s += &real_line("dtmax", self.dtmax, "time between dumps");
        s += &int_line(
            "nmax",
            self.nmax,
            "maximum number of timesteps (0=just get derivs and stop)",
        );
        if self.rhofinal_cgs > 0.0 {
            s += &real_line(
                "rhofinal_cgs",
                self.rhofinal_cgs,
                "maximum allowed density (cgs) (<=0 to ignore)",
            );
        }
        s += &int_line(
            "nout",
            self.nout,
            "write dumpfile every n dtmax (-ve=ignore)",
        );
        s += &time_line(
            "twallmax",
            self.twallmax,
            "maximum wall time (hhh:mm, 000:00=ignore)",
        );
        s += &int_line("nfulldump", self.nfulldump, "full dump every n dumps");
        if self.nmaxdumps > 0 {
            s += &int_line(
                "nmaxdumps",
                self.nmaxdumps,
                "stop after n full dumps (-ve=ignore)",
            );
        }
        s += &int_line(
            "iverbose",
            self.iverbose,
            "verboseness of log (-1=quiet 0=default 1=allsteps 2=debug 5=max)",
        );
        s += &time_line(
            "dtwallmax",
            self.dtwallmax,
            "maximum wall time between dumps (hhh:mm, 000:00=ignore)",
        );
        s += "\n# options controlling accuracy\n";
        s += &real_line("C_cour", self.c_cour, "Courant factor");
        s += &real_line("C_force", self.c_force, "dt_force factor");
        s += &real_line(
            "tolv",
            self.tolv,
            "tolerance on v iterations in timestepping",
        );
        if layout.gravity {
            s += &real_line(
                "tree_accuracy",
                self.tree_accuracy,
                "tree opening criterion (0.0-1.0)",
            );
        }
        if let Some(g) = self.selfgravity {
            s += &logical_line(
                "selfgravity",
                g,
                "self-gravity on/off, overriding the dump (sph only)",
            );
        }
        if self.dtmin > 0.0 {
            s += &real_line(
                "dtmin",
                self.dtmin,
                "timestep floor: stop below it (sph only)",
            );
        }
        if self.tol_energy != TOL_ENERGY {
            s += &real_line(
                "tol_energy",
                self.tol_energy,
                "warn when E_tot drifts by this fraction (sph only)",
            );
        }
        if self.tol_momentum != TOL_MOMENTUM {
            s += &real_line(
                "tol_momentum",
                self.tol_momentum,
                "warn when |P| drifts by this fraction of sum m|v| (sph only)",
            );
        }
        if self.kernel != crate::kernel::KernelKind::Cubic {
            s += &string_line(
                "kernel",
                self.kernel.name(),
                "SPH kernel (cubic or quintic; sph only)",
            );
        }
        s += &real_line(
            "hfact",
            self.hfact,
            "h in units of particle spacing [h = hfact(m/rho)^(1/3)]",
        );
        s += &real_line("tolh", self.tolh, "tolerance on h-rho iterations");
        s += "\n# shock capturing\n";
        s += &real_line("alpha", self.alpha, "MINIMUM shock viscosity parameter");
        s += &real_line(
            "alphamax",
            self.alphamax,
            "MAXIMUM shock viscosity parameter",
        );
        s += &real_line("beta", self.beta, "non-linear shock viscosity parameter");
        if self.avdecayconst != crate::hydro::switch::AVDECAY {
            s += &real_line(
                "avdecayconst",
                self.avdecayconst,
                "decay time constant for viscosity switches",
            );
        }
        if self.av_reconstruct {
            s += &logical_line(
                "av_reconstruct",
                self.av_reconstruct,
                "viscosity on velocities reconstructed to pair midpoints (sph only)",
            );
        }
        if self.ieos == 2 {
            s += &real_line("alphau", self.alphau, "shock conductivity parameter");
        }
        s += "\n# options controlling equation of state\n";
        s += &int_line(
            "ieos",
            self.ieos,
            "eqn of state (1=isoth;2=adiab;3=locally iso;8=barotropic)",
        );
        s += &real_line("mu", self.mu, "mean molecular weight");
        if self.ieos == 8 {
            s += &real_line(
                "drhocrit",
                self.drhocrit,
                "transition size between rhocrit0 & 1 (fraction of rhocrit0; barotropic eos)",
            );
            for k in 0..5 {
                s += &real_line(
                    &format!("rhocrit{k}"),
                    self.rhocrit[k],
                    &format!("critical density {k} in g/cm^3 (barotropic eos)"),
                );
            }
            for k in 0..4 {
                s += &real_line(
                    &format!("gamma{}", k + 1),
                    self.gammas[k],
                    &format!("adiabatic index {} (barotropic eos)", k + 1),
                );
            }
        }
        if self.ieos == 2 {
            s += &int_line(
                "ipdv_heating",
                self.ipdv_heating,
                "heating from PdV work (0=off, 1=on)",
            );
            s += &int_line(
                "ishock_heating",
                self.ishock_heating,
                "shock heating (0=off, 1=on)",
            );
            s += "\n# options controlling cooling\n";
            s += &int_line("icooling", self.icooling, "cooling function (0=off)");
        }
        if layout.sinks_section {
            s += "\n# options controlling sink particles\n";
            s += &int_line(
                "isink_potential",
                self.isink_potential,
                "sink potential (0=1/r,1=surf)",
            );
            s += &int_line(
                "icreate_sinks",
                self.icreate_sinks,
                "allow automatic sink particle creation",
            );
            if self.icreate_sinks > 0 {
                s += &real_line(
                    "rho_crit_cgs",
                    self.rho_crit_cgs,
                    "density above which sink particles are created (g/cm^3)",
                );
                s += &real_line(
                    "r_crit",
                    self.r_crit,
                    "critical radius for point mass creation (no new sinks < r_crit from existing sink)",
                );
                s += &real_line(
                    "h_acc",
                    self.h_acc,
                    "accretion radius for new sink particles",
                );
                s += &real_line(
                    "h_soft_sinkgas",
                    self.h_soft_sinkgas,
                    "softening length for new sink particles",
                );
            }
            s += &real_line(
                "h_soft_sinksink",
                self.h_soft_sinksink,
                "softening length between sink particles",
            );
            s += &real_line(
                "f_acc",
                self.f_acc,
                "particles < f_acc*h_acc accreted without checks",
            );
            if self.icreate_sinks > 0 {
                s += &real_line(
                    "r_merge_uncond",
                    self.r_merge_uncond,
                    "sinks will unconditionally merge within this separation",
                );
                s += &real_line(
                    "r_merge_cond",
                    self.r_merge_cond,
                    "sinks will merge if bound within this radius",
                );
            }
        }
        s += "\n# options relating to external forces\n";
        s += &int_line(
            "iexternalforce",
            self.iexternalforce,
            "1=star,2=coro,3=bina,4=prdr,5=toru,6=toys,7=exte,8=spir,9=Lens,10=dens,11=Eins,",
        );
        s += "\n# options controlling physical viscosity\n";
        s += &int_line(
            "irealvisc",
            self.irealvisc,
            "physical viscosity type (0=none,1=const,2=Shakura/Sunyaev)",
        );
        s += &real_line(
            "shearparam",
            self.shearparam,
            "magnitude of shear viscosity (irealvisc=1) or alpha_SS (irealvisc=2)",
        );
        s += &real_line("bulkvisc", self.bulkvisc, "magnitude of bulk viscosity");
        s += "\n# options for injecting/removing particles\n";
        s += &real_line(
            "rkill",
            self.rkill,
            "deactivate particles outside this radius (<0 is off)",
        );
        s += "\n# optional outputs\n";
        s += &logical_line("curlv", self.curlv, "output curl v in dump files");
        s += &logical_line(
            "track_lum",
            self.track_lum,
            "write du/dt to dump files (for a \"lightcurve\")",
        );
        if self.calc_erot {
            s += &logical_line("calc_erot", self.calc_erot, "include E_rot in the ev_file");
        }
        s += &logical_line("gw", self.gw, "calculate gravitational wave strain");
        s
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
            rhocrit: [0.0, 1e-13, 1e-10, 1e-3, 1e-1],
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
        assert_eq!(p.rhocrit, q.rhocrit);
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
