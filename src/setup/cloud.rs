//! What a user must check before a star-formation run, computed by `sph setup` for the cloud
//! scenes: mass, radius, mean density, free-fall time, sound speed, Jeans mass, the energy
//! ratios α = E_therm/|E_grav| and β = E_rot/|E_grav|, and a suggested tmax.

pub use crate::astro::{erot, free_fall_time, jeans_mass_cgs};
use crate::particles::Particles;
use crate::units::{PC, SOLARM, Units, YEAR};

/// Gravitational energy (code units, G = 1) of a sphere of mass M and radius R whose enclosed
/// mass fraction is `mfrac(r/R)`: E = −G M²/R ∫₀¹ f(x)/x df.
pub fn egrav_profile(mass: f64, radius: f64, g: f64, mfrac: impl Fn(f64) -> f64) -> f64 {
    let n = 20000;
    let mut e = 0.0;
    let mut f0 = 0.0;
    for k in 1..=n {
        let x = k as f64 / n as f64;
        let xm = (k as f64 - 0.5) / n as f64;
        let f1 = mfrac(x);
        e += mfrac(xm) / xm * (f1 - f0);
        f0 = f1;
    }
    -g * mass * mass / radius * e
}

/// The report lines. `egrav` and `ekin_turb` in code units; `cs2` code units.
#[allow(clippy::too_many_arguments)]
pub fn report(
    p: &Particles,
    units: &Units,
    radius: f64,
    t_kelvin: f64,
    mu: f64,
    cs2: f64,
    egrav: f64,
    ekin: f64,
) -> (Vec<String>, f64) {
    let mass: f64 = (0..p.len()).map(|i| p.mass(i)).sum();
    let vol = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    let rho = mass / vol;
    let rho_cgs = rho * units.unit_density();
    let g = units.g_code();
    let tff = free_fall_time(g, rho);
    let yr = units.utime / YEAR;
    let etherm = 1.5 * mass * cs2;
    let er = erot(p);
    let alpha = etherm / egrav.abs();
    let beta = er / egrav.abs();
    let mj = jeans_mass_cgs(t_kelvin, mu, rho_cgs) / SOLARM;
    let cs = cs2.sqrt() * units.unit_velocity();
    let lines = vec![
        format!(
            "particles: {}, particle mass {:.4e} Msun",
            p.len(),
            p.massoftype[0] * units.umass / SOLARM
        ),
        format!(
            "total mass {:.4} Msun, radius {:.4} pc = {:.1} au",
            mass * units.umass / SOLARM,
            radius * units.udist / PC,
            radius
        ),
        format!("mean density {rho_cgs:.4e} g/cm^3 ({rho:.4e} code units)"),
        format!(
            "free-fall time of the mean density {:.4e} yr ({tff:.4e} code units)",
            tff * yr
        ),
        format!(
            "isothermal sound speed {:.4e} cm/s (T = {t_kelvin:.3} K, mu = {mu})",
            cs
        ),
        format!(
            "Jeans mass at the mean density {mj:.4} Msun ({:.2} Jeans masses in the cloud)",
            mass * units.umass / SOLARM / mj
        ),
        format!(
            "alpha = E_therm/|E_grav| = {alpha:.4}, beta = E_rot/|E_grav| = {beta:.4e}, E_kin/|E_grav| = {:.4e}",
            ekin / egrav.abs()
        ),
    ];
    (lines, tff)
}

/// Runtime parameters of a star-formation scene: G = 1 units, cubic kernel, h_fact 1.2, global
/// timestep, sinks on (keys as the `.in` of Phantom's reference r2sphere run).
pub fn run_params(
    sp: &super::scene::SceneParams,
    tff: f64,
    ieos: i64,
    mu: f64,
) -> crate::error::Result<crate::params::Params> {
    let mut prm = crate::params::Params {
        tmax: sp.positive("tmax_tff")? * tff,
        dtmax: sp.positive("dtmax_tff")? * tff,
        hfact: 1.2,
        nfulldump: 1,
        ieos,
        mu,
        drhocrit: 0.0,
        rhocrit0: 0.0,
        rhocrit1: 1e-13,
        rhocrit2: 1e-10,
        rhocrit3: 1e-3,
        rhocrit4: 1e-1,
        gamma1: 1.4,
        gamma2: 1.1,
        gamma3: 5.0 / 3.0,
        gamma4: 1.1,
        icreate_sinks: 1,
        rho_crit_cgs: sp.positive("rho_crit")?,
        r_crit: sp.positive("r_crit_au")?,
        h_acc: sp.positive("h_acc_au")?,
        f_acc: sp.real_in("f_acc", 1e-3, 1.0)?,
        ..crate::params::Params::default()
    };
    prm.calc_erot = true;
    Ok(prm)
}

/// The EOS of a cloud scene: isothermal at c_s², or Phantom's barotropic EOS (ieos 8, γ = 1.4
/// above 1e-13 g cm⁻³, 1.1 above 1e-10, 5/3 above 1e-3) built on it. Returns (EOS, ieos).
pub fn eos_of(name: &str, cs2: f64, units: &Units) -> (crate::eos::Eos, i64) {
    use crate::eos::{Barotropic, Eos};
    if name == "barotropic" {
        let ud = units.unit_density();
        (
            Eos::Barotropic(Barotropic::new(
                cs2,
                [1e-13 / ud, 1e-10 / ud, 1e-3 / ud, 1e-1 / ud],
                [1.4, 1.1, 5.0 / 3.0, 1.1],
            )),
            8,
        )
    } else {
        (Eos::Isothermal { cs2 }, 1)
    }
}

/// Suggested-tmax line for the report.
pub fn tmax_line(prm: &crate::params::Params, units: &Units, tff: f64) -> String {
    let yr = units.utime / YEAR;
    format!(
        "suggested tmax: {:.6e} code units = {:.4} kyr ({:.3} t_ff); dumps every {:.4} kyr",
        prm.tmax,
        prm.tmax * yr / 1e3,
        prm.tmax / tff,
        prm.dtmax * yr / 1e3
    )
}

/// A standard normal deviate (Box–Muller) from the scene's generator.
pub fn gaussian(rng: &mut crate::rng::XorShift) -> f64 {
    let u1 = rng.next_f64().max(1e-300);
    let u2 = rng.next_f64();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
