//! Gravity between sinks and gas and between sinks (physics.md "Sinks"): softened with the
//! cubic-spline kernel of length `hsoft` (the sink's own, for sink–gas; `h_soft_sinksink` between
//! sinks), plain 1/r² when it is 0. Every pair force is applied equal and opposite, so linear
//! momentum is conserved to round-off.

use crate::gravity::softening;
use crate::particles::{Particles, Sink, V3};
use rayon::prelude::*;

/// The pair kernel per unit G M of the source: (φ'(r)/r, φ(r)), so that the acceleration is
/// −G M φ'(r)/r r_vec and the potential G M φ(r) (softened below 2 h_soft, else 1/r³ and −1/r).
#[inline]
fn kernel(r: f64, hsoft: f64) -> (f64, f64) {
    if hsoft > 0.0 && r < 2.0 * hsoft {
        (
            softening::force(r, hsoft) / r,
            softening::potential(r, hsoft),
        )
    } else {
        let ri = 1.0 / r;
        (ri * ri * ri, -ri)
    }
}

/// What sink gravity adds to a derivative evaluation.
#[derive(Clone, Debug, Default)]
pub struct SinkField {
    /// Acceleration of each sink: total, and the sink–sink part.
    pub acc: Vec<V3>,
    pub fss: Vec<V3>,
    /// Sink–sink potential energy.
    pub epot_ss: f64,
    /// For each gas particle, max over sinks of G M/r³ (the sink time-step criterion).
    pub fonr: Vec<f64>,
}

/// Add the sinks' pull to the gas accelerations `acc` and their potential per unit mass to
/// `phi`; return the sinks' accelerations (from gas and each other) and the sink–sink energy.
pub fn sink_gravity(
    p: &Particles,
    sinks: &[Sink],
    g: f64,
    h_soft_sinksink: f64,
    acc: &mut [V3],
    phi: &mut [f64],
    out: &mut SinkField,
) {
    let n = p.len();
    let ns = sinks.len();
    out.fonr.clear();
    out.acc.clear();
    out.acc.resize(ns, V3::zeros());
    out.fss.clear();
    out.fss.resize(ns, V3::zeros());
    out.epot_ss = 0.0;
    if ns == 0 {
        // no sinks, no per-particle arrays (fonr, and the callers' acc and phi stay empty)
        return;
    }
    out.fonr.resize(n, 0.0);
    // one pass over the gas in fixed chunks: each chunk updates its particles and returns its
    // part of the reaction on every sink; the parts are added in chunk order, so the sum is the
    // same for any thread count
    const CHUNK: usize = 4096;
    let parts: Vec<Vec<V3>> = acc
        .par_chunks_mut(CHUNK)
        .zip(phi.par_chunks_mut(CHUNK))
        .zip(out.fonr.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(c, ((ac, pc), fc))| {
            let mut react = vec![V3::zeros(); ns];
            for (j, ((a, ph), fonr)) in ac.iter_mut().zip(pc).zip(fc).enumerate() {
                let i = c * CHUNK + j;
                if !p.is_live_gas(i) {
                    continue;
                }
                for (s, r) in sinks.iter().zip(react.iter_mut()) {
                    let dx = p.pos[i] - s.pos;
                    let (f, pot) = kernel(dx.norm(), s.h_soft);
                    *a -= dx * (g * s.mass * f);
                    *ph += g * s.mass * pot;
                    *fonr = fonr.max(g * s.mass * f);
                    *r += dx * (g * p.mass(i) * f);
                }
            }
            react
        })
        .collect();
    for part in &parts {
        for (a, r) in out.acc.iter_mut().zip(part) {
            *a += r;
        }
    }
    for a in 0..ns {
        for b in a + 1..ns {
            let dx = sinks[b].pos - sinks[a].pos;
            let (f, pot) = kernel(dx.norm(), h_soft_sinksink);
            out.fss[a] += dx * (g * sinks[b].mass * f);
            out.fss[b] -= dx * (g * sinks[a].mass * f);
            out.epot_ss += g * sinks[a].mass * sinks[b].mass * pot;
        }
    }
    for k in 0..ns {
        let f = out.fss[k];
        out.acc[k] += f;
    }
}

/// The sink time-step limit (Phantom's C_force/√(max G M/r³), Price et al. 2018 eq. 78) over gas
/// particles and between sinks.
pub fn sink_timestep(
    sinks: &[Sink],
    field: &SinkField,
    g: f64,
    h_soft_sinksink: f64,
    c_force: f64,
) -> f64 {
    let fmax_gas = field.fonr.iter().cloned().fold(0.0, f64::max);
    let mut fmax = fmax_gas;
    for a in 0..sinks.len() {
        for b in a + 1..sinks.len() {
            let r = (sinks[b].pos - sinks[a].pos).norm();
            let (f, _) = kernel(r, h_soft_sinksink);
            fmax = fmax.max(g * (sinks[a].mass + sinks[b].mass) * f);
        }
    }
    if fmax > 0.0 {
        c_force / fmax.sqrt()
    } else {
        f64::INFINITY
    }
}
