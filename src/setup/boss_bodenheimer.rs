//! `boss-bodenheimer`: the standard fragmentation test (Boss & Bodenheimer 1979; Bate et al.
//! 1995): a uniform isothermal sphere in solid-body rotation with an m = 2 perturbation
//! ρ = ρ0 (1 + A cos 2φ), made by moving each lattice particle in azimuth so that the mass
//! between 0 and φ becomes φ + (A/2) sin 2φ (times the unperturbed value). Code units: au, Msun,
//! G = 1.

use super::SetupOut;
use super::cloud::{report, run_params, tmax_line};
use super::scene::SceneParams;
use super::sphere::lattice_ball;
use crate::boundary::Domain;
use crate::error::Result;
use crate::particles::{IGAS, Particles, V3};
use crate::state::State;
use crate::units::{AU, SOLARM, Units};

/// φ with φ + (A/2) sin 2φ = φ0 (Newton; the map is monotonic for A < 1).
fn perturbed_azimuth(phi0: f64, a: f64) -> f64 {
    let mut phi = phi0;
    for _ in 0..50 {
        let f = phi + 0.5 * a * (2.0 * phi).sin() - phi0;
        let df = 1.0 + a * (2.0 * phi).cos();
        let step = f / df;
        phi -= step;
        if step.abs() < 1e-15 {
            break;
        }
    }
    phi
}

pub fn build(sp: &SceneParams) -> Result<SetupOut> {
    let units = Units::with_g_one(AU, SOLARM);
    let n = sp.int_in("n_particles", 100, 50_000_000)? as usize;
    let mass = sp.positive("M_cloud")?;
    let radius = sp.positive("R_cloud_cm")? / AU;
    let cs = sp.positive("cs_cgs")? / units.unit_velocity();
    let cs2 = cs * cs;
    let omega = sp.f64("angvel") * units.utime;
    let amp = sp.real_in("amplitude", 0.0, 0.99)?;
    let pts = lattice_ball(n);
    let np = pts.len();
    let m = mass / np as f64;
    let rho = mass / (4.0 / 3.0 * std::f64::consts::PI * radius.powi(3));
    let mut parts = Particles::default();
    parts.massoftype[0] = m;
    for x in &pts {
        let x = x * radius;
        let rc = (x[0] * x[0] + x[1] * x[1]).sqrt();
        let phi = perturbed_azimuth(x[1].atan2(x[0]), amp);
        let x = V3::new(rc * phi.cos(), rc * phi.sin(), x[2]);
        let rho_i = rho * (1.0 + amp * (2.0 * phi).cos());
        let v = V3::new(-omega * x[1], omega * x[0], 0.0);
        parts.push(x, v, 1.2 * (m / rho_i).cbrt(), IGAS);
    }
    let eos_name = sp.choice("eos", &["isothermal", "barotropic"])?;
    let (eos, ieos) = super::cloud::eos_of(&eos_name, cs2, &units);
    let mut st = State::new(parts, Domain::open(), units, eos, 1.2);
    st.gravity = true;
    st.rhozero = rho;
    let g = units.g_code();
    let egrav = -0.6 * g * mass * mass / radius;
    // the temperature that gives this c_s for μ = 2.381 (for the report)
    let mu = 2.381;
    let t_k = crate::units::temperature_of_cs2(cs2, mu, &units);
    let (mut lines, tff) = report(&st.parts, &st.units, radius, t_k, mu, cs2, egrav, {
        (0..st.parts.len())
            .map(|i| 0.5 * m * st.parts.vel[i].norm_squared())
            .sum()
    });
    lines.push(format!(
        "m = 2 perturbation amplitude {amp}; Boss & Bodenheimer's alpha = 0.26, beta = 0.16"
    ));
    let prm = run_params(sp, tff, ieos, mu)?;
    lines.push(tmax_line(&prm, &units, tff));
    Ok(SetupOut {
        state: st,
        params: prm,
        report: lines,
    })
}
