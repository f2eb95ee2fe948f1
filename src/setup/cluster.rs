//! `cluster`: a uniform isothermal sphere with turbulent velocities (see [`super::turbulence`])
//! scaled to a virial ratio E_kin/|E_grav|, E_grav = −3GM²/5R; bulk motion removed. Code units:
//! au, Msun, G = 1.

use super::SetupOut;
use super::cloud::{eos_of, report, run_params, tmax_line};
use super::scene::SceneParams;
use super::sphere::lattice_ball;
use super::turbulence::velocity_field;
use crate::boundary::Domain;
use crate::error::Result;
use crate::particles::{IGAS, Particles, V3};
use crate::state::State;
use crate::units::cs2_code;
use crate::units::{AU, PC, SOLARM, Units};

pub fn build(sp: &SceneParams) -> Result<SetupOut> {
    let units = Units::with_g_one(AU, SOLARM);
    let g = units.g_code();
    let n = sp.int_in("n_particles", 100, 50_000_000)? as usize;
    let mass = sp.positive("M_cloud")?;
    let radius = sp.positive("R_cloud")? * PC / AU;
    let t_k = sp.positive("Temperature")?;
    let mu = sp.positive("mu")?;
    let cs2 = cs2_code(t_k, mu, &units);
    let eos_name = sp.choice("eos", &["isothermal", "barotropic"])?;
    let virial = sp.real_in("virial_ratio", 0.0, 100.0)?;
    let power = sp.real_in("power_index", -10.0, 0.0)?;
    let k_max = sp.int_in("k_max", 1, 64)?;
    let seed = sp.int_in("seed", 0, i64::MAX)? as u64;

    let pts: Vec<V3> = lattice_ball(n).into_iter().map(|x| x * radius).collect();
    let np = pts.len();
    let m = mass / np as f64;
    let rho = mass / (4.0 / 3.0 * std::f64::consts::PI * radius.powi(3));
    let mut v = velocity_field(&pts, 2.0 * radius, k_max, power, seed);
    let vmean = v.iter().fold(V3::zeros(), |a, x| a + x) / np as f64;
    v.iter_mut().for_each(|x| *x -= vmean);
    let egrav = -0.6 * g * mass * mass / radius;
    let ekin0: f64 = v.iter().map(|x| 0.5 * m * x.norm_squared()).sum();
    let scale = if ekin0 > 0.0 {
        (virial * egrav.abs() / ekin0).sqrt()
    } else {
        0.0
    };
    let mut parts = Particles::default();
    parts.massoftype[0] = m;
    let h = 1.2 * (m / rho).cbrt();
    for (x, vel) in pts.iter().zip(&v) {
        parts.push(*x, vel * scale, h, IGAS);
    }
    let (eos, ieos) = eos_of(&eos_name, cs2, &units);
    let mut st = State::new(parts, Domain::open(), units, eos, 1.2);
    st.gravity = true;
    st.rhozero = rho;
    let ekin = ekin0 * scale * scale;
    let (mut lines, tff) = report(&st.parts, &st.units, radius, t_k, mu, cs2, egrav, ekin);
    let vrms = (2.0 * ekin / mass).sqrt();
    lines.push(format!(
        "turbulence: P(k) ∝ k^{power}, k ≤ {k_max}, seed {seed}: rms velocity {:.4e} cm/s = Mach {:.2}",
        vrms * units.unit_velocity(),
        vrms / cs2.sqrt()
    ));
    let prm = run_params(sp, tff, ieos, mu)?;
    lines.push(tmax_line(&prm, &units, tff));
    Ok(SetupOut {
        state: st,
        params: prm,
        report: lines,
    })
}
