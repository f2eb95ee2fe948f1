//! The lab's collapsing cloud (`r2sphere`) and Shu's singular isothermal sphere (`shu`): a
//! sphere with ρ ∝ (r² + r_c²)^(−p/2), built by stretch-mapping the close-packed ball Phantom's
//! `set_sphere` builds for the number asked (the same sites; random
//! placement would seed spurious fragments), at rest or in solid-body rotation about z, with the
//! centre of mass at the origin, and optionally a seed sink at the centre. Code units: au,
//! Msun, G = 1 (as Phantom's star-formation setups).

use super::SetupOut;
use super::cloud::{egrav_profile, eos_of, report, run_params, tmax_line};
use super::scene::SceneParams;
use super::sphere::{phantom_ball, stretch_map};
use crate::boundary::Domain;
use crate::error::{Error, Result};
use crate::particles::{IGAS, Particles, Sink, V3};
use crate::state::State;
use crate::units::cs2_code;
use crate::units::{AU, PC, SOLARM, Units, YEAR};

pub const HFACT: f64 = 1.2;

/// Enclosed mass fraction M(<xR)/M for ρ ∝ (r² + c²)^(−p/2), c = r_core/R, by quadrature
/// (closed forms exist only for some p).
fn mass_fraction(p: f64, c: f64) -> impl Fn(f64) -> f64 {
    let n = 4000;
    // cumulative ∫ r² ρ dr on a grid uniform in √x (resolves the core)
    let mut xs = Vec::with_capacity(n + 1);
    let mut cum = Vec::with_capacity(n + 1);
    let f = |x: f64| x * x * (x * x + c * c).powf(-0.5 * p);
    let (mut s, mut xprev) = (0.0, 0.0);
    for k in 0..=n {
        let x = (k as f64 / n as f64).powi(2);
        if k > 0 {
            let xm = 0.5 * (x + xprev);
            s += (x - xprev) * (f(xprev) + 4.0 * f(xm) + f(x)) / 6.0;
        }
        xs.push(x);
        cum.push(s);
        xprev = x;
    }
    let total = s;
    move |x: f64| {
        let x = x.clamp(0.0, 1.0);
        let k = xs.partition_point(|&v| v < x).clamp(1, n);
        let (x0, x1) = (xs[k - 1], xs[k]);
        let w = if x1 > x0 { (x - x0) / (x1 - x0) } else { 0.0 };
        (cum[k - 1] + w * (cum[k] - cum[k - 1])) / total
    }
}

pub fn build(sp: &SceneParams) -> Result<SetupOut> {
    let shu = sp.str("scene") == "shu";
    let units = Units::with_g_one(AU, SOLARM);
    let n = sp.int_in("n_particles", 100, 50_000_000)? as usize;
    let radius = sp.positive("R_cloud")? * PC / AU;
    let p_rho = sp.real_in("rho_power", 0.0, 2.9)?;
    let c = sp.real_in("r_core", 0.0, 1.0)?;
    let t_k = sp.positive("Temperature")?;
    let mu = sp.positive("mu")?;
    let cs2 = cs2_code(t_k, mu, &units);
    let g = units.g_code();
    let mass = if shu {
        // M_SIS = 2 cs² R / G
        sp.positive("A")? * 2.0 * cs2 * radius / g
    } else {
        sp.positive("M_cloud")?
    };
    let omega = sp.f64("angvel") * units.utime;
    let eos_name = sp.choice("eos", &["isothermal", "barotropic"])?;
    let h_acc = sp.positive("h_acc_au")?;
    let m_seed = sp.real_in("M_seed", 0.0, 1e3)?;
    if m_seed >= mass {
        return Err(Error::Input(format!(
            "M_seed = {m_seed} Msun is not smaller than the cloud mass {mass:.4} Msun"
        )));
    }

    let mfrac = mass_fraction(p_rho, c);
    let mut pts = phantom_ball(n);
    stretch_map(&mut pts, radius, &mfrac);
    let np = pts.len();
    let m = (mass - m_seed) / np as f64;
    // centre of mass to the origin
    let com = pts.iter().fold(V3::zeros(), |a, x| a + x) / np as f64;
    // density normalisation: M = 4π ρ0 R³ ∫ x² (x² + c²)^(−p/2) dx
    let norm = {
        let k = 20000;
        let mut s = 0.0;
        for j in 0..k {
            let x = (j as f64 + 0.5) / k as f64;
            s += x * x * (x * x + c * c).powf(-0.5 * p_rho) / k as f64;
        }
        (mass - m_seed) / (4.0 * std::f64::consts::PI * radius.powi(3) * s)
    };
    let mut parts = Particles::default();
    parts.massoftype[0] = m;
    for x in &pts {
        let x = x - com;
        let r = x.norm() / radius;
        let rho = norm * (r * r + c * c).powf(-0.5 * p_rho);
        let v = V3::new(-omega * x[1], omega * x[0], 0.0);
        parts.push(x, v, HFACT * (m / rho).cbrt(), IGAS);
    }
    let (eos, ieos) = eos_of(&eos_name, cs2, &units);
    let mut st = State::new(parts, Domain::open(), units, eos, HFACT);
    st.gravity = true;
    let vol = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    st.rhozero = mass / vol;
    if m_seed > 0.0 {
        st.sinks.push(Sink {
            mass: m_seed,
            h_acc,
            maccreted: 0.0,
            ..Default::default()
        });
    }

    let egrav = egrav_profile(mass - m_seed, radius, g, &mfrac)
        - g * m_seed * (mass - m_seed) * mean_inverse_radius(&mfrac) / radius;
    let ekin: f64 = (0..st.parts.len())
        .map(|i| 0.5 * m * st.parts.vel[i].norm_squared())
        .sum();
    let (mut lines, tff) = report(&st.parts, &st.units, radius, t_k, mu, cs2, egrav, ekin);
    let prm = run_params(sp, tff, ieos, mu)?;
    let yr = units.utime / YEAR;
    let msis = 2.0 * cs2 * radius / g;
    lines.push(format!(
        "M / M_SIS = {:.3} (M_SIS = 2 cs^2 R/G = {msis:.4} Msun); Shu's rate 0.975 cs^3/G = {:.4e} Msun/yr",
        mass / msis,
        0.975 * cs2.powf(1.5) / g / yr
    ));
    if m_seed > 0.0 {
        lines.push(format!("seed sink of {m_seed} Msun at the centre"));
    }
    lines.push(tmax_line(&prm, &units, tff));
    Ok(SetupOut {
        state: st,
        params: prm,
        report: lines,
    })
}

/// ⟨R/r⟩ over the mass (for the seed's potential energy): ∫ df / x.
fn mean_inverse_radius(mfrac: &impl Fn(f64) -> f64) -> f64 {
    let n = 20000;
    let mut s = 0.0;
    let mut f0 = 0.0;
    for k in 1..=n {
        let x = k as f64 / n as f64;
        let f1 = mfrac(x);
        s += (f1 - f0) / ((k as f64 - 0.5) / n as f64);
        f0 = f1;
    }
    s
}
