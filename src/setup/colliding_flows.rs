//! Colliding isothermal flows: a close-packed lattice filling −½ < x < ½ (open in x, periodic
//! in y and z), the half x < 0 moving at +M c_s and the half x > 0 at −M c_s. The flows meet at
//! x = 0 and make a layer bounded by two isothermal shocks.
//! In the frame of a shock the inflow is at w = v + v_s, and mass flux and momentum give
//! ρ₂/ρ₁ = w²/c_s² and v_s = c_s²/w, so w = (v + √(v² + 4c_s²))/2 ([`jump`]).

use super::SetupOut;
use super::lattice::{close_packed, close_packed_density_bias, dy_of, dz_of};
use super::scene::SceneParams;
use crate::boundary::Domain;
use crate::eos::Eos;
use crate::error::Result;
use crate::kernel::Cubic;
use crate::particles::{IGAS, Particles, V3};
use crate::state::State;
use crate::units::Units;

pub const HFACT: f64 = 1.2;

/// The isothermal jump of a stream at speed v (sound speed c) stopped by its mirror image:
/// (ρ₂/ρ₁, shock speed in the lab frame).
pub fn jump(v: f64, c: f64) -> (f64, f64) {
    let w = 0.5 * (v + (v * v + 4.0 * c * c).sqrt());
    (w * w / (c * c), c * c / w)
}

pub fn build(sp: &SceneParams) -> Result<SetupOut> {
    let nx = sp.int_in("nx", 4, 4096)? as usize;
    let ny = sp.int_in("ny", 2, 1024)? as usize;
    let rho0 = sp.positive("rho0")?;
    let mach = sp.positive("mach")?;
    let jitter = sp.real_in("jitter", 0.0, 0.5)?;
    let dx = 1.0 / nx as f64;
    let ny = ny + ny % 2;
    let (ly, lz) = (ny as f64 * dy_of(dx), ny as f64 * dz_of(dx));
    let min = V3::new(-0.5, -0.5 * ly, -0.5 * lz);
    let mut pts = close_packed(min, nx, ny, ny, dx);
    // optional random displacements (a fraction of dx, each axis) so that the streams'
    // particles are not lined up in columns along the flow
    if jitter > 0.0 {
        let mut r = crate::rng::XorShift(0x9E37_79B9_7F4A_7C15);
        for x in &mut pts {
            for k in 0..3 {
                x[k] += jitter * dx * (2.0 * r.next_f64() - 1.0);
            }
        }
    }
    let m = rho0 * ly * lz / pts.len() as f64 / close_packed_density_bias::<Cubic>(HFACT);
    let h = HFACT * (m / rho0).cbrt();
    let cs = 1.0;
    let v = mach * cs;
    let mut p = Particles::default();
    p.massoftype[(IGAS - 1) as usize] = m;
    // left stream first: iorig 1 ..= n/2 for x < 0
    let mut order: Vec<&V3> = pts.iter().collect();
    order.sort_by(|a, b| (a[0] >= 0.0).cmp(&(b[0] >= 0.0)));
    for x in order {
        let vx = if x[0] < 0.0 { v } else { -v };
        p.push(*x, V3::new(vx, 0.0, 0.0), h, IGAS);
    }
    // open in x: the streams' tails expand into vacuum at about c_s (in a periodic x they would
    // part at 2v, leaving particles with nothing around them); periodic in y and z
    let domain = Domain {
        min,
        max: -min,
        periodic: [false, true, true],
    };
    let mut st = State::new(
        p,
        domain,
        Units::unity(),
        Eos::Isothermal { cs2: cs * cs },
        HFACT,
    );
    st.rhozero = rho0;
    let prm = sp.run_params(1, HFACT)?;
    let (ratio, vs) = jump(v, cs);
    let report = vec![
        format!(
            "particles: {} ({nx} per unit length, cross-section {ly:.4} x {lz:.4}), mass {m:.6e}",
            st.parts.len()
        ),
        format!("streams at +-{v} (Mach {mach}), c_s = {cs}"),
        format!("jump: rho2/rho1 = {ratio:.6e}, shocks move out at {vs:.4e}"),
    ];
    Ok(SetupOut {
        state: st,
        params: prm,
        report,
    })
}

/// The dense layer of a colliding-flows state, measured as the tests and the layer study do.
#[derive(Clone, Copy, Debug)]
pub struct Layer {
    /// Particles stopped in the layer (|v_x| < a tenth of the stream speed, |x| < ¼).
    pub count: usize,
    /// Median SPH density of the layer's inner half (the outer parts are the shocks, smoothed
    /// over a few h), in units of the streams' ρ₀.
    pub median_rho: f64,
    /// Largest density in the layer.
    pub max_rho: f64,
    /// The jump condition ρ₂/ρ₁ and the shocks' speed.
    pub ratio: f64,
    pub vs: f64,
    /// How far the two streams reach into each other, in units of the layer's mean h (< 0:
    /// a gap).
    pub overlap_h: f64,
    /// The layer's mass over the volume its particles span (cross-section × x extent): the
    /// density as the particles' positions have it, whatever the kernel estimates.
    pub geometric_rho: f64,
}

/// Measure the layer (streams at ±`mach` c_s, c_s = 1, ρ₀ = 1; the left stream is the
/// first half of the particles by `iorig`, as [`build`] numbers them).
pub fn layer(st: &State, mach: f64) -> Layer {
    let (ratio, vs) = jump(mach, 1.0);
    let p = &st.parts;
    let n = p.len();
    let layer: Vec<usize> = (0..n)
        .filter(|&i| p.h[i] > 0.0 && p.vel[i][0].abs() < 0.1 * mach && p.pos[i][0].abs() < 0.25)
        .collect();
    let inner = 0.5 * vs * st.time;
    let mut rho: Vec<f64> = layer
        .iter()
        .filter(|&&i| p.pos[i][0].abs() < inner.max(1e-300))
        .map(|&i| st.rho_from_h(i))
        .collect();
    if rho.is_empty() {
        rho = layer.iter().map(|&i| st.rho_from_h(i)).collect();
    }
    rho.sort_by(f64::total_cmp);
    let median_rho = rho.get(rho.len() / 2).copied().unwrap_or(f64::NAN);
    let max_rho = layer
        .iter()
        .map(|&i| st.rho_from_h(i))
        .fold(f64::NAN, f64::max);
    // the streams apart: the left one (iorig ≤ n/2) against the right one inside the layer
    let edge = |left: bool| {
        layer
            .iter()
            .filter(|&&i| (p.iorig[i] as usize <= n / 2) == left)
            .map(|&i| if left { p.pos[i][0] } else { -p.pos[i][0] })
            .fold(f64::MIN, f64::max)
    };
    let h_layer = layer.iter().map(|&i| p.h[i]).sum::<f64>() / layer.len().max(1) as f64;
    let (x0, x1) = layer.iter().fold((f64::MAX, f64::MIN), |(a, b), &i| {
        (a.min(p.pos[i][0]), b.max(p.pos[i][0]))
    });
    let d = &st.domain;
    let area = (d.max[1] - d.min[1]) * (d.max[2] - d.min[2]);
    let mass: f64 = layer.iter().map(|&i| p.mass(i)).sum();
    Layer {
        geometric_rho: mass / (area * (x1 - x0)),
        count: layer.len(),
        median_rho,
        max_rho,
        ratio,
        vs,
        overlap_h: (edge(true) + edge(false)) / h_layer,
    }
}
