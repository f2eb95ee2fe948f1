//! The Sedov–Taylor blast wave: a uniform periodic box on a close-packed lattice with energy E
//! put into u with a kernel profile of width 2h about the centre (as Phantom's sedov setup).

use super::SetupOut;
use super::lattice::{close_packed, dy_of, dz_of, even_count};
use super::scene::SceneParams;
use crate::boundary::Domain;
use crate::eos::Eos;
use crate::error::Result;
use crate::kernel;
use crate::particles::{IGAS, Particles, V3};
use crate::state::State;
use crate::units::Units;

pub const HFACT: f64 = 1.2;

pub fn build(sp: &SceneParams) -> Result<SetupOut> {
    let nx = sp.int_in("nx", 4, 2048)? as usize;
    let rho0 = sp.positive("rho0")?;
    let e = sp.positive("energy")?;
    let u0 = sp.real_in("u_ambient", 0.0, f64::MAX)?;
    let gamma = sp.real_in("gamma", 1.0001, 10.0)?;
    let dx = 1.0 / nx as f64;
    let ny = even_count(1.0, dy_of(dx));
    let nz = even_count(1.0, dz_of(dx));
    let l = V3::new(1.0, ny as f64 * dy_of(dx), nz as f64 * dz_of(dx));
    let min = -0.5 * l;
    let pts = close_packed(min, nx, ny, nz, dx);
    let n = pts.len();
    let m = rho0 * l[0] * l[1] * l[2]
        / n as f64
        / super::lattice::close_packed_density_bias::<crate::kernel::Cubic>(HFACT);
    let h = HFACT * (m / rho0).cbrt();
    let mut p = Particles::default();
    p.massoftype[(IGAS - 1) as usize] = m;
    // kernel-profile weights about the centre, h_blast = h (support 2 hfact dx_eff)
    let w: Vec<f64> = pts.iter().map(|x| kernel::w(x.norm(), h)).collect();
    let wsum: f64 = w.iter().map(|wi| m * wi).sum();
    for (x, wi) in pts.iter().zip(&w) {
        p.push(*x, V3::zeros(), h, IGAS);
        p.u.push(u0 + e * wi / wsum);
    }
    let domain = Domain {
        min,
        max: -min,
        periodic: [true; 3],
    };
    let mut st = State::new(p, domain, Units::unity(), Eos::Adiabatic { gamma }, HFACT);
    st.rhozero = rho0;
    let prm = sp.run_params(2, HFACT)?;
    let nhot = w.iter().filter(|&&x| x > 0.0).count();
    let tmax = prm.tmax;
    let report = vec![
        format!(
            "particles: {n} ({nx} x {ny} x {nz}), box {:.4} x {:.4} x {:.4}, mass {m:.6e}",
            l[0], l[1], l[2]
        ),
        format!("blast energy {e} in {nhot} particles"),
        format!(
            "Sedov-Taylor radius at tmax = {tmax}: {:.4}",
            crate::exact::sedov::radius(e, rho0, tmax, gamma)
        ),
    ];
    Ok(SetupOut {
        state: st,
        params: prm,
        report,
    })
}
