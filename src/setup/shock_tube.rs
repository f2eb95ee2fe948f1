//! The Sod shock tube as Phantom's shock setup builds it: close-packed lattices left and right of
//! x = 0 with equal particle masses (so the density ratio sets the spacing ratio), fixed boundary
//! particles (type 3) at both x ends, periodic in y and z.

use super::SetupOut;
use super::lattice::{close_packed, close_packed_density_bias, dy_of, dz_of};
use super::scene::SceneParams;
use crate::boundary::Domain;
use crate::eos::Eos;
use crate::error::{Error, Result};
use crate::kernel::KernelKind;
use crate::params::Params;
use crate::particles::{IBOUNDARY, IGAS, Particles, V3};
use crate::state::State;
use crate::units::Units;

pub fn build(sp: &SceneParams) -> Result<SetupOut> {
    let nx = sp.int_in("nx", 4, 4096)? as usize;
    let ny = sp.int_in("ny", 4, 1024)? as usize;
    let rho_l = sp.positive("rho_left")?;
    let rho_r = sp.positive("rho_right")?;
    let p_l = sp.positive("p_left")?;
    let p_r = sp.positive("p_right")?;
    let gamma = sp.real_in("gamma", 1.0001, 10.0)?;
    let kernel =
        KernelKind::parse(&sp.choice("kernel", &["cubic", "quintic"])?).unwrap_or_default();
    let hfact = sp.real_in("hfact", 1.0, 2.0)?;
    let bias = crate::with_kernel!(kernel, K => close_packed_density_bias::<K>(hfact));
    let ratio = (rho_l / rho_r).cbrt();
    let iratio = ratio.round();
    if (ratio - iratio).abs() > 1e-9
        || iratio < 1.0
        || !ny.is_multiple_of(2 * iratio as usize)
        || !nx.is_multiple_of(iratio as usize)
    {
        return Err(Error::Input(format!(
            "{}: rho_left/rho_right must be the cube of an integer k with ny divisible by 2k and nx by k (found ratio {})",
            sp.path.display(),
            rho_l / rho_r
        )));
    }
    let k = iratio as usize;
    let (xl, xr) = (-0.5, 0.5);
    let dxl = (0.0 - xl) / nx as f64;
    let dxr = dxl * k as f64;
    let ly = ny as f64 * dy_of(dxl);
    let lz = ny as f64 * dz_of(dxl);
    let min_l = V3::new(xl, -0.5 * ly, -0.5 * lz);
    let left = close_packed(min_l, nx, ny, ny, dxl);
    let right = close_packed(
        V3::new(0.0, -0.5 * ly, -0.5 * lz),
        nx / k,
        ny / k,
        ny / k,
        dxr,
    );
    let vol_l = 0.5 * ly * lz;
    let m = rho_l * vol_l / left.len() as f64 / bias;
    let h_l = hfact * (m / rho_l).cbrt();
    let h_r = hfact * (m / rho_r).cbrt();
    let mut p = Particles::default();
    p.massoftype[(IGAS - 1) as usize] = m;
    p.massoftype[(IBOUNDARY - 1) as usize] = m;
    // boundary layers two kernel supports deep, so every gas particle sees a full
    // neighbourhood of boundary particles that themselves have full neighbourhoods
    let wl = 2.0 * kernel.radkern() * h_l;
    let wr = 2.0 * kernel.radkern() * h_r;
    let u_l = p_l / ((gamma - 1.0) * rho_l);
    let u_r = p_r / ((gamma - 1.0) * rho_r);
    for (pts, h, u) in [(&left, h_l, u_l), (&right, h_r, u_r)] {
        for x in pts.iter() {
            let t = if x[0] < xl + wl || x[0] > xr - wr {
                IBOUNDARY
            } else {
                IGAS
            };
            p.push(*x, V3::zeros(), h, t);
            p.u.push(u);
        }
    }
    let domain = Domain {
        min: V3::new(xl - 0.5 * dxr, -0.5 * ly, -0.5 * lz),
        max: V3::new(xr + 0.5 * dxr, 0.5 * ly, 0.5 * lz),
        periodic: [false, true, true],
    };
    let mut st = State::new(p, domain, Units::unity(), Eos::Adiabatic { gamma }, hfact);
    st.rhozero = rho_l;
    let prm = Params {
        kernel,
        ..sp.run_params(2, hfact)?
    };
    let n = st.parts.len();
    let nb = st.parts.count_of_type(IBOUNDARY);
    let cl = (gamma * p_l / rho_l).sqrt();
    let report = vec![
        format!(
            "particles: {n} ({} gas, {nb} fixed boundary), mass {m:.6e} each",
            n - nb
        ),
        format!("left spacing dx = {dxl:.6e}, cross-section {ly:.4} x {lz:.4} (periodic)"),
        format!(
            "sound speed left {cl:.6}, right {:.6}",
            (gamma * p_r / rho_r).sqrt()
        ),
        format!(
            "rarefaction head reaches x = {:.4} and the shock x ~ 0.37 at t = 0.2",
            -cl * 0.2
        ),
    ];
    Ok(SetupOut {
        state: st,
        params: prm,
        report,
    })
}
