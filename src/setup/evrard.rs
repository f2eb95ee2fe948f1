//! The Evrard (1988) collapse: an adiabatic sphere with ρ = M/(2πR² r), u = 0.05 G M/R, at rest;
//! M = R = G = 1 (units with G = 1 and udist = umass = 1). Self-gravity on.

use super::SetupOut;
use super::scene::SceneParams;
use super::sphere::{lattice_ball, stretch_map};
use crate::boundary::Domain;
use crate::eos::Eos;
use crate::error::Result;
use crate::particles::{IGAS, Particles, V3};
use crate::state::State;
use crate::units::Units;

pub const HFACT: f64 = 1.2;

pub fn build(sp: &SceneParams) -> Result<SetupOut> {
    let n = sp.int_in("n_particles", 100, 50_000_000)? as usize;
    let mass = sp.positive("mass")?;
    let radius = sp.positive("radius")?;
    let u0 = sp.positive("u0")?;
    let gamma = sp.real_in("gamma", 1.0001, 10.0)?;
    let mut pts = lattice_ball(n);
    // ρ ∝ 1/r: M(<r)/M = (r/R)²
    stretch_map(&mut pts, radius, |x| x * x);
    let np = pts.len();
    let mut p = Particles::default();
    let m = mass / np as f64;
    p.massoftype[0] = m;
    for x in &pts {
        let r = x.norm().max(1e-3 * radius);
        let rho = mass / (2.0 * std::f64::consts::PI * radius * radius * r);
        p.push(*x, V3::zeros(), HFACT * (m / rho).cbrt(), IGAS);
        p.u.push(u0);
    }
    let units = Units::with_g_one(1.0, 1.0);
    let mut st = State::new(p, Domain::open(), units, Eos::Adiabatic { gamma }, HFACT);
    st.gravity = true;
    st.rhozero = 3.0 * mass / (4.0 * std::f64::consts::PI * radius.powi(3));
    let prm = sp.run_params(2, HFACT)?;
    let tff = (std::f64::consts::PI * std::f64::consts::PI * radius.powi(3) / (8.0 * mass)).sqrt();
    let report = vec![
        format!("particles: {np}, mass {m:.6e} each"),
        format!(
            "E_grav (analytic, rho ~ 1/r) = {:.4}, E_therm = {:.4}",
            -2.0 / 3.0 * mass * mass / radius,
            u0 * mass
        ),
        format!("free-fall time of the mean density: {tff:.4}"),
    ];
    Ok(SetupOut {
        state: st,
        params: prm,
        report,
    })
}
