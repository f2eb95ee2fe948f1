//! The `.in` keys as one table: for each key its field, kind (how it is read and written),
//! default, Phantom's name, whose key it is (Phantom's or sph's own), unit, the comment the
//! writer puts beside it, and when the writer writes it; grouped in Phantom's sections, each
//! with the condition under which it is written. The `Params` struct, its `Default`, the reader
//! of one key and the `.in` writer all follow from the table (the [`in_keys`] macro), so a key
//! added is one line.

use super::{IND_TOL_ENERGY, InLayout, TOL_ENERGY, TOL_MOMENTUM};
use crate::io::infile::{self, int_line, logical_line, real_line, string_line, time_line};
use crate::kernel::KernelKind;

/// Whose key it is: Phantom's (Phantom reads it) or sph's own (Phantom would warn of it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Owner {
    Phantom,
    Sph,
}

/// One row of the table, for documentation and checks.
#[derive(Clone, Copy, Debug)]
pub struct KeyInfo {
    pub key: &'static str,
    pub owner: Owner,
    pub unit: &'static str,
    pub comment: &'static str,
    pub section: &'static str,
}

/// How a kind of value is read from and written to the `.in`.
pub trait InKind {
    type T;
    fn parse(key: &str, v: &str) -> Result<Self::T, String>;
    fn line(key: &str, v: &Self::T, comment: &str) -> String;
}

pub struct Real;
pub struct Int;
pub struct Logical;
pub struct Text;
/// A duration written hhh:mm (read hhh:mm, hhh:mm:ss or seconds).
pub struct Time;
pub struct Kernel;
/// T or F, or absent (None: not written).
pub struct MaybeLogical;

impl InKind for Real {
    type T = f64;
    fn parse(key: &str, v: &str) -> Result<f64, String> {
        infile::real(v).ok_or_else(|| format!("'{key}' expects a real number, found '{v}'"))
    }
    fn line(key: &str, v: &f64, comment: &str) -> String {
        real_line(key, *v, comment)
    }
}

impl InKind for Int {
    type T = i64;
    fn parse(key: &str, v: &str) -> Result<i64, String> {
        infile::int(v).ok_or_else(|| format!("'{key}' expects an integer, found '{v}'"))
    }
    fn line(key: &str, v: &i64, comment: &str) -> String {
        int_line(key, *v, comment)
    }
}

impl InKind for Logical {
    type T = bool;
    fn parse(key: &str, v: &str) -> Result<bool, String> {
        infile::logical(v).ok_or_else(|| format!("'{key}' expects T or F, found '{v}'"))
    }
    fn line(key: &str, v: &bool, comment: &str) -> String {
        logical_line(key, *v, comment)
    }
}

impl InKind for Text {
    type T = String;
    fn parse(_key: &str, v: &str) -> Result<String, String> {
        Ok(v.to_string())
    }
    fn line(key: &str, v: &String, comment: &str) -> String {
        string_line(key, v, comment)
    }
}

impl InKind for Time {
    type T = f64;
    fn parse(key: &str, v: &str) -> Result<f64, String> {
        infile::time_value(v).ok_or_else(|| format!("'{key}' expects hhh:mm, found '{v}'"))
    }
    fn line(key: &str, v: &f64, comment: &str) -> String {
        time_line(key, *v, comment)
    }
}

impl InKind for Kernel {
    type T = KernelKind;
    fn parse(key: &str, v: &str) -> Result<KernelKind, String> {
        KernelKind::parse(v).ok_or_else(|| format!("'{key}' expects cubic or quintic, found '{v}'"))
    }
    fn line(key: &str, v: &KernelKind, comment: &str) -> String {
        string_line(key, v.name(), comment)
    }
}

impl InKind for MaybeLogical {
    type T = Option<bool>;
    fn parse(key: &str, v: &str) -> Result<Option<bool>, String> {
        Logical::parse(key, v).map(Some)
    }
    fn line(key: &str, v: &Option<bool>, comment: &str) -> String {
        v.map_or(String::new(), |b| logical_line(key, b, comment))
    }
}

/// The table → `Params`, `Default`, `Params::set_key`, `Params::to_in_string` and [`KEYS`].
/// Each key: `field: Kind = default, "name", Owner, "unit", "comment"` and optionally
/// `if |p, l| condition` (written only when it holds); each section
/// `"title" if |p, l| condition { keys }`.
macro_rules! in_keys {
    ($(
        $title:literal if $swhen:expr => {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $kind:ident = $default:expr, $key:literal, $owner:ident, $unit:literal,
                $comment:literal $(, if $when:expr)? ;
            )*
        }
    )*) => {
        /// Runtime parameters: Phantom's `.in` keys with Phantom's defaults, and sph's own (the
        /// table in params/keys.rs).
        #[derive(Clone, Debug, PartialEq)]
        pub struct Params {
            $($(
                $(#[doc = $doc])*
                pub $field: <$kind as InKind>::T,
            )*)*
        }

        impl Default for Params {
            fn default() -> Self {
                Params { $($( $field: $default, )*)* }
            }
        }

        /// Every key of the table, in the writer's order.
        pub const KEYS: &[KeyInfo] = &[
            $($(
                KeyInfo { key: $key, owner: Owner::$owner, unit: $unit, comment: $comment, section: $title },
            )*)*
        ];

        impl Params {
            /// Set the key of that name from its text; None if the table has no such key.
            pub(super) fn set_key(&mut self, key: &str, v: &str) -> Option<Result<(), String>> {
                match key {
                    $($( $key => Some(<$kind as InKind>::parse(key, v).map(|x| self.$field = x)), )*)*
                    _ => None,
                }
            }

            /// The `.in` text in Phantom's layout (phantom-formats.md §6), stamped `when`.
            pub fn to_in_string(&self, layout: InLayout, when: &str) -> String {
                let (p, l) = (self, &layout);
                let mut s = format!(
                    "# Runtime options file for Phantom, written {when}\n\
                     # Options not present assume their default values\n\
                     # This file is updated automatically after a full dump\n"
                );
                $(
                    let section: fn(&Params, &InLayout) -> bool = $swhen;
                    if section(p, l) {
                        s += concat!("\n# ", $title, "\n");
                        $(
                            if in_keys!(@when p, l $(, $when)?) {
                                s += &<$kind as InKind>::line($key, &p.$field, $comment);
                            }
                        )*
                    }
                )*
                s
            }
        }
    };
    (@when $p:ident, $l:ident) => { true };
    (@when $p:ident, $l:ident, $w:expr) => {{
        let w: fn(&Params, &InLayout) -> bool = $w;
        w($p, $l)
    }};
}

in_keys! {
    "job name" if |_, _| true => {
        logfile: Text = "sph01.log".into(), "logfile", Phantom, "-", "file to which output is directed";
        dumpfile: Text = "sph_00000.tmp".into(), "dumpfile", Phantom, "-", "dump file to start from";
    }
    "options controlling run time and input/output" if |_, _| true => {
        tmax: Real = 10.0, "tmax", Phantom, "code time", "end time";
        dtmax: Real = 1.0, "dtmax", Phantom, "code time", "time between dumps";
        nmax: Int = -1, "nmax", Phantom, "-", "maximum number of timesteps (0=just get derivs and stop)";
        /// Stop when the densest particle reaches this density [g cm⁻³] (0 = never).
        rhofinal_cgs: Real = 0.0, "rhofinal_cgs", Phantom, "g/cm^3", "maximum allowed density (cgs) (<=0 to ignore)", if |p, _| p.rhofinal_cgs > 0.0;
        nout: Int = -1, "nout", Phantom, "-", "write dumpfile every n dtmax (-ve=ignore)";
        /// Wall-time limit [s] (0 = none): the run stops at the last full dump that fits.
        twallmax: Time = 0.0, "twallmax", Phantom, "s", "maximum wall time (hhh:mm, 000:00=ignore)";
        nfulldump: Int = 10, "nfulldump", Phantom, "-", "full dump every n dumps";
        /// Stop after this many full dumps in one run (≤ 0 = no limit).
        nmaxdumps: Int = -1, "nmaxdumps", Phantom, "-", "stop after n full dumps (-ve=ignore)", if |p, _| p.nmaxdumps > 0;
        iverbose: Int = 0, "iverbose", Phantom, "-", "verboseness of log (-1=quiet 0=default 1=allsteps 2=debug 5=max)";
        /// Most wall time between two dumps [s] (0 = no limit): a longer stretch ends with a
        /// restart dump.
        dtwallmax: Time = 24.0 * 3600.0, "dtwallmax", Phantom, "s", "maximum wall time between dumps (hhh:mm, 000:00=ignore)";
    }
    "options controlling accuracy" if |_, _| true => {
        c_cour: Real = 0.3, "C_cour", Phantom, "-", "Courant factor";
        c_force: Real = 0.25, "C_force", Phantom, "-", "dt_force factor";
        /// The corrector's tolerance on the velocity-dependent forces (Phantom's measure).
        tolv: Real = 1e-2, "tolv", Phantom, "code velocity", "tolerance on v iterations in timestepping";
        tree_accuracy: Real = 0.5, "tree_accuracy", Phantom, "-", "tree opening criterion (0.0-1.0)", if |_, l| l.gravity;
        /// Self-gravity on or off regardless of the dump (absent = as the dump says: on for
        /// Phantom dumps whose file id has `+grav`).
        selfgravity: MaybeLogical = None, "selfgravity", Sph, "-", "self-gravity on/off, overriding the dump (sph only)", if |p, _| p.selfgravity.is_some();
        /// Individual timesteps (power-of-two bins of dtmax, Phantom's default build) instead
        /// of the global timestep.
        ind_timesteps: Logical = false, "ind_timesteps", Sph, "-", "individual timesteps in power-of-two bins of dtmax (sph only)", if |p, _| p.ind_timesteps;
        /// With individual timesteps, the Saitoh–Makino limiter and waking (off only to show
        /// what they are for).
        ind_limiter: Logical = true, "ind_limiter", Sph, "-", "timestep limiter with individual timesteps (sph only)", if |p, _| p.ind_timesteps && !p.ind_limiter;
        /// With individual timesteps in adiabatic runs, each particle's KDK energy error per
        /// step, ⅛ m dt² |Δ|a|²|, is held below this fraction of its mass's share of
        /// E_kin + E_therm + |E_pot| (0 = no such limit).
        ind_tol_energy: Real = IND_TOL_ENERGY, "ind_tol_energy", Sph, "-", "per-particle energy-error limit with individual timesteps (0=off; sph only)", if |p, _| p.ind_timesteps && p.ind_tol_energy != IND_TOL_ENERGY;
        /// Timestep floor (0 = [`super::DTMIN_FRACTION`] × dtmax): a step below it stops the
        /// run with the particle and criterion that set it.
        dtmin: Real = 0.0, "dtmin", Sph, "code time", "timestep floor: stop below it (sph only)", if |p, _| p.dtmin > 0.0;
        /// Conservation watch: warn when the total energy of an adiabatic run drifts by more
        /// than this fraction of its initial value.
        tol_energy: Real = TOL_ENERGY, "tol_energy", Sph, "-", "warn when E_tot drifts by this fraction (sph only)", if |p, _| p.tol_energy != TOL_ENERGY;
        /// … or the linear momentum by more than this fraction of Σ m|v|.
        tol_momentum: Real = TOL_MOMENTUM, "tol_momentum", Sph, "-", "warn when |P| drifts by this fraction of sum m|v| (sph only)", if |p, _| p.tol_momentum != TOL_MOMENTUM;
        /// SPH kernel (written only when not the default cubic).
        kernel: Kernel = KernelKind::Cubic, "kernel", Sph, "-", "SPH kernel (cubic or quintic; sph only)", if |p, _| p.kernel != KernelKind::Cubic;
        hfact: Real = 1.2, "hfact", Phantom, "-", "h in units of particle spacing [h = hfact(m/rho)^(1/3)]";
        tolh: Real = 1e-4, "tolh", Phantom, "-", "tolerance on h-rho iterations";
    }
    "shock capturing" if |_, _| true => {
        alpha: Real = 0.0, "alpha", Phantom, "-", "MINIMUM shock viscosity parameter";
        alphamax: Real = 1.0, "alphamax", Phantom, "-", "MAXIMUM shock viscosity parameter";
        beta: Real = 2.0, "beta", Phantom, "-", "non-linear shock viscosity parameter";
        /// Decay constant of the switch's α (τ = h / (avdecayconst c_s)); Phantom's fixed 0.1,
        /// read from older Phantom `.in` files.
        avdecayconst: Real = crate::hydro::switch::AVDECAY, "avdecayconst", Phantom, "-", "decay time constant for viscosity switches", if |p, _| p.avdecayconst != crate::hydro::switch::AVDECAY;
        /// The viscosity acts on velocities reconstructed to each pair's midpoint (off =
        /// Phantom's form): no viscous heating in smooth converging flow.
        av_reconstruct: Logical = false, "av_reconstruct", Sph, "-", "viscosity on velocities reconstructed to pair midpoints (sph only)", if |p, _| p.av_reconstruct;
        alphau: Real = 1.0, "alphau", Phantom, "-", "shock conductivity parameter", if |p, _| p.ieos == 2;
    }
    "options controlling equation of state" if |_, _| true => {
        ieos: Int = 2, "ieos", Phantom, "-", "eqn of state (1=isoth;2=adiab;3=locally iso;8=barotropic)";
        mu: Real = 2.381, "mu", Phantom, "-", "mean molecular weight";
        drhocrit: Real = 0.5, "drhocrit", Phantom, "-", "transition size between rhocrit0 & 1 (fraction of rhocrit0; barotropic eos)", if |p, _| p.ieos == 8;
        rhocrit0: Real = 1e-18, "rhocrit0", Phantom, "g/cm^3", "critical density 0 in g/cm^3 (barotropic eos)", if |p, _| p.ieos == 8;
        rhocrit1: Real = 1e-14, "rhocrit1", Phantom, "g/cm^3", "critical density 1 in g/cm^3 (barotropic eos)", if |p, _| p.ieos == 8;
        rhocrit2: Real = 1e-10, "rhocrit2", Phantom, "g/cm^3", "critical density 2 in g/cm^3 (barotropic eos)", if |p, _| p.ieos == 8;
        rhocrit3: Real = 1e-3, "rhocrit3", Phantom, "g/cm^3", "critical density 3 in g/cm^3 (barotropic eos)", if |p, _| p.ieos == 8;
        rhocrit4: Real = 1e-1, "rhocrit4", Phantom, "g/cm^3", "critical density 4 in g/cm^3 (barotropic eos)", if |p, _| p.ieos == 8;
        gamma1: Real = 1.4, "gamma1", Phantom, "-", "adiabatic index 1 (barotropic eos)", if |p, _| p.ieos == 8;
        gamma2: Real = 1.1, "gamma2", Phantom, "-", "adiabatic index 2 (barotropic eos)", if |p, _| p.ieos == 8;
        gamma3: Real = 5.0 / 3.0, "gamma3", Phantom, "-", "adiabatic index 3 (barotropic eos)", if |p, _| p.ieos == 8;
        gamma4: Real = 1.1, "gamma4", Phantom, "-", "adiabatic index 4 (barotropic eos)", if |p, _| p.ieos == 8;
        ipdv_heating: Int = 1, "ipdv_heating", Phantom, "-", "heating from PdV work (0=off, 1=on)", if |p, _| p.ieos == 2;
        ishock_heating: Int = 1, "ishock_heating", Phantom, "-", "shock heating (0=off, 1=on)", if |p, _| p.ieos == 2;
    }
    "options controlling cooling" if |p, _| p.ieos == 2 => {
        icooling: Int = 0, "icooling", Phantom, "-", "cooling function (0=off)";
    }
    "options controlling sink particles" if |_, l| l.sinks_section => {
        isink_potential: Int = 0, "isink_potential", Phantom, "-", "sink potential (0=1/r,1=surf)";
        icreate_sinks: Int = 0, "icreate_sinks", Phantom, "-", "allow automatic sink particle creation";
        rho_crit_cgs: Real = 1e-10, "rho_crit_cgs", Phantom, "g/cm^3", "density above which sink particles are created (g/cm^3)", if |p, _| p.icreate_sinks > 0;
        r_crit: Real = 5e-3, "r_crit", Phantom, "code length", "critical radius for point mass creation (no new sinks < r_crit from existing sink)", if |p, _| p.icreate_sinks > 0;
        h_acc: Real = 1e-3, "h_acc", Phantom, "code length", "accretion radius for new sink particles", if |p, _| p.icreate_sinks > 0;
        h_soft_sinkgas: Real = 0.0, "h_soft_sinkgas", Phantom, "code length", "softening length for new sink particles", if |p, _| p.icreate_sinks > 0;
        h_soft_sinksink: Real = 0.0, "h_soft_sinksink", Phantom, "code length", "softening length between sink particles";
        f_acc: Real = 0.8, "f_acc", Phantom, "-", "particles < f_acc*h_acc accreted without checks";
        r_merge_uncond: Real = 0.0, "r_merge_uncond", Phantom, "code length", "sinks will unconditionally merge within this separation", if |p, _| p.icreate_sinks > 0;
        r_merge_cond: Real = 0.0, "r_merge_cond", Phantom, "code length", "sinks will merge if bound within this radius", if |p, _| p.icreate_sinks > 0;
    }
    "options relating to external forces" if |_, _| true => {
        iexternalforce: Int = 0, "iexternalforce", Phantom, "-", "1=star,2=coro,3=bina,4=prdr,5=toru,6=toys,7=exte,8=spir,9=Lens,10=dens,11=Eins,";
    }
    "options controlling physical viscosity" if |_, _| true => {
        irealvisc: Int = 0, "irealvisc", Phantom, "-", "physical viscosity type (0=none,1=const,2=Shakura/Sunyaev)";
        shearparam: Real = 0.1, "shearparam", Phantom, "-", "magnitude of shear viscosity (irealvisc=1) or alpha_SS (irealvisc=2)";
        bulkvisc: Real = 0.0, "bulkvisc", Phantom, "-", "magnitude of bulk viscosity";
    }
    "options for injecting/removing particles" if |_, _| true => {
        rkill: Real = -1.0, "rkill", Phantom, "code length", "deactivate particles outside this radius (<0 is off)";
    }
    "optional outputs" if |_, _| true => {
        curlv: Logical = false, "curlv", Phantom, "-", "output curl v in dump files";
        track_lum: Logical = false, "track_lum", Phantom, "-", "write du/dt to dump files (for a \"lightcurve\")";
        calc_erot: Logical = false, "calc_erot", Phantom, "-", "include E_rot in the ev_file", if |p, _| p.calc_erot;
        gw: Logical = false, "gw", Phantom, "-", "calculate gravitational wave strain";
    }
}

impl Params {
    /// rhocrit0..4 [g cm⁻³].
    pub fn rhocrit(&self) -> [f64; 5] {
        [
            self.rhocrit0,
            self.rhocrit1,
            self.rhocrit2,
            self.rhocrit3,
            self.rhocrit4,
        ]
    }
    /// gamma1..4.
    pub fn gammas(&self) -> [f64; 4] {
        [self.gamma1, self.gamma2, self.gamma3, self.gamma4]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every key once; a Params with every conditional key switched on is written and read
    /// back equal, so reader and writer agree on every row of the table.
    #[test]
    fn every_key_round_trips() {
        let mut names: Vec<&str> = KEYS.iter().map(|k| k.key).collect();
        names.sort_unstable();
        let n = names.len();
        names.dedup();
        assert_eq!(names.len(), n, "a key appears twice");
        let p = Params {
            ieos: 8,
            rhofinal_cgs: 1e-9,
            nmaxdumps: 3,
            selfgravity: Some(false),
            dtmin: 1e-9,
            tol_energy: 0.05,
            tol_momentum: 1e-3,
            kernel: KernelKind::Quintic,
            avdecayconst: 0.2,
            av_reconstruct: true,
            icreate_sinks: 1,
            calc_erot: true,
            // values the .in's 10-digit reals hold exactly
            gamma3: 1.5,
            ..Params::default()
        };
        let layout = InLayout {
            gravity: true,
            sinks_section: true,
        };
        let text = p.to_in_string(layout, "now");
        let mut q = Params::default();
        for e in crate::io::infile::parse(&text).unwrap() {
            q.set_key(&e.key, &e.value)
                .unwrap_or_else(|| panic!("written key '{}' not in the table", e.key))
                .unwrap();
        }
        // the ieos = 2 keys are not written for ieos = 8: the rest must match
        assert_eq!(
            Params {
                alphau: p.alphau,
                ..q
            },
            p
        );
    }
}
