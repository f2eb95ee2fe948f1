//! Noh's (1987) implosion in 3D: a uniform ball of radius 1 at density ρ₀ and tiny u₀, every
//! particle moving at v₀ toward the centre. The exact solution (γ-law gas): a shock moving out at
//! v_s = (γ − 1) v₀/2; behind it ρ = ρ₀ ((γ+1)/(γ−1))³, u = v₀²/2, at rest; ahead of it
//! ρ = ρ₀ (1 + v₀t/r)² (converging flow). See [`crate::exact::noh`].

use super::SetupOut;
use super::scene::SceneParams;
use super::sphere::lattice_ball;
use crate::boundary::Domain;
use crate::eos::Eos;
use crate::error::Result;
use crate::particles::{IGAS, Particles, V3};
use crate::state::State;
use crate::units::Units;

pub const HFACT: f64 = 1.2;

pub fn build(sp: &SceneParams) -> Result<SetupOut> {
    let n = sp.int_in("n_particles", 100, 50_000_000)? as usize;
    let rho0 = sp.positive("rho0")?;
    let v0 = sp.positive("v0")?;
    let u0 = sp.positive("u0")?;
    let gamma = sp.real_in("gamma", 1.0001, 10.0)?;
    let pts = lattice_ball(n);
    let np = pts.len();
    let m = rho0 * 4.0 / 3.0 * std::f64::consts::PI / np as f64;
    let h = HFACT * (m / rho0).cbrt();
    let mut p = Particles::default();
    p.massoftype[0] = m;
    for x in &pts {
        let r = x.norm();
        let v = if r > 0.0 { -v0 / r * *x } else { V3::zeros() };
        p.push(*x, v, h, IGAS);
        p.u.push(u0);
    }
    let mut st = State::new(
        p,
        Domain::open(),
        Units::unity(),
        Eos::Adiabatic { gamma },
        HFACT,
    );
    st.rhozero = rho0;
    let mut prm = sp.run_params(2, HFACT)?;
    prm.av_reconstruct = sp.choice("viscosity", &["reconstructed", "phantom"])? == "reconstructed";
    let t = prm.tmax;
    let (rs, rho2) = crate::exact::noh::shock(v0, gamma, t);
    let report = vec![
        format!("particles: {np} in the unit ball, mass {m:.6e} each"),
        format!(
            "Mach number of the infall: {:.3e}",
            v0 / (gamma * (gamma - 1.0) * u0).sqrt()
        ),
        format!(
            "viscosity: {}",
            if prm.av_reconstruct {
                "reconstructed to pair midpoints (av_reconstruct = T in the .in)"
            } else {
                "Phantom's form"
            }
        ),
        format!(
            "exact at tmax = {t}: shock at r = {rs:.4}, post-shock rho = {:.2}, u = {:.3}",
            rho2 * rho0,
            0.5 * v0 * v0
        ),
    ];
    Ok(SetupOut {
        state: st,
        params: prm,
        report,
    })
}
