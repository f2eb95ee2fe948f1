//! Gravity between sinks and gas and between sinks (physics.md "Sinks"): softened with the
//! cubic-spline kernel of length `hsoft` (the sink's own, for sink–gas; `h_soft_sinksink` between
//! sinks), plain 1/r² when it is 0. Every pair force is applied equal and opposite, so linear
//! momentum is conserved to round-off.

use crate::gravity::softening;
use crate::lanes::{F4, LANES};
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

/// Sums over the gas of every rank, where the particles are held distributed: the own
/// particles' place among the local ones and the first one's in the global order, and the
/// one-rank partial sums (over the fixed runs of [`crate::parallel::SUM_CHUNK`] particles, in
/// order) of `width` values a particle, from the own parts of the runs that start here
/// (`runs`) and `head(k, out)` writing own particle k's values before the first of them
/// (collective; src/domains/sums.rs, `sums_across_runs`).
pub trait GasSums: Sync {
    fn own(&self) -> std::ops::Range<usize>;
    fn first(&self) -> u64;
    fn run_sums(
        &self,
        width: usize,
        head: &dyn Fn(usize, &mut [f64]),
        runs: Vec<Vec<f64>>,
    ) -> Vec<f64>;
}

/// Add the sinks' pull to the gas accelerations `acc` and their potential per unit mass to
/// `phi`; return the sinks' accelerations (from gas and each other) and the sink–sink energy.
/// With `across` (distributed), the gas's pull on the sinks is summed over every rank's own
/// particles, with the one-rank bits; the local particles (own and halo) get the sinks' pull.
#[allow(clippy::too_many_arguments)]
pub fn sink_gravity(
    p: &Particles,
    sinks: &[Sink],
    g: f64,
    h_soft_sinksink: f64,
    acc: &mut [V3],
    phi: &mut [f64],
    out: &mut SinkField,
    across: Option<&dyn GasSums>,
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
    // same for any thread count. (Distributed, the own particles are cut where the one-rank
    // sum's runs start in the global order, so that each own chunk from such a start is its
    // run's own part, summed as one rank sums it.)
    const CHUNK: usize = crate::parallel::SUM_CHUNK;
    let (starts, run_chunk): (Vec<usize>, Vec<usize>) = match across {
        None => ((0..n).step_by(CHUNK).collect(), Vec::new()),
        Some(x) => {
            let own = x.own();
            let head = (x.first().next_multiple_of(CHUNK as u64) - x.first()) as usize;
            let runs = (own.start + head..own.end).step_by(CHUNK);
            let mut starts: Vec<usize> = (0..own.start).step_by(CHUNK).collect();
            if head > 0 && !own.is_empty() {
                starts.push(own.start);
            }
            let first_run = starts.len();
            starts.extend(runs.clone());
            let run_chunk = (first_run..starts.len()).collect();
            starts.extend((own.end..n).step_by(CHUNK));
            (starts, run_chunk)
        }
    };
    let mut pieces = Vec::with_capacity(starts.len());
    {
        let (mut ac, mut pc, mut fc) = (&mut acc[..], &mut phi[..], &mut out.fonr[..]);
        for (k, &s) in starts.iter().enumerate() {
            let e = starts.get(k + 1).copied().unwrap_or(n);
            let (a, ar) = ac.split_at_mut(e - s);
            let (p_, pr) = pc.split_at_mut(e - s);
            let (f_, fr) = fc.split_at_mut(e - s);
            pieces.push((s, a, p_, f_));
            (ac, pc, fc) = (ar, pr, fr);
        }
    }
    let parts: Vec<Vec<V3>> = pieces
        .into_par_iter()
        .map(|(i0, ac, pc, fc)| {
            let mut react = vec![V3::zeros(); ns];
            let len = ac.len();
            let full = len - len % LANES;
            for j in (0..full).step_by(LANES) {
                let idx: [usize; LANES] = std::array::from_fn(|l| i0 + j + l);
                gas_lanes(
                    p,
                    sinks,
                    g,
                    idx,
                    &mut ac[j..j + LANES],
                    &mut pc[j..j + LANES],
                    &mut fc[j..j + LANES],
                    &mut react,
                );
            }
            for j in full..len {
                let i = i0 + j;
                if p.is_live_gas(i) {
                    gas_one(
                        p, sinks, g, i, &mut ac[j], &mut pc[j], &mut fc[j], &mut react,
                    );
                }
            }
            react
        })
        .collect();
    match across {
        None => {
            for part in &parts {
                for (a, r) in out.acc.iter_mut().zip(part) {
                    *a += r;
                }
            }
        }
        Some(x) => {
            // the runs' own parts from the chunks; a head's particles one by one, each
            // particle's pull on every sink as gas_one adds it (the lanes give the same bits)
            let runs: Vec<Vec<f64>> = run_chunk
                .iter()
                .map(|&c| parts[c].iter().flat_map(|r| [r[0], r[1], r[2]]).collect())
                .collect();
            let first = x.own().start;
            let flat = x.run_sums(
                3 * ns,
                &|k, v| {
                    let i = first + k;
                    if !p.is_live_gas(i) {
                        return;
                    }
                    let gm = g * p.mass(i);
                    for (s, v) in sinks.iter().zip(v.chunks_exact_mut(3)) {
                        let dx = p.pos[i] - s.pos;
                        let (f, _) = kernel(dx.norm(), s.h_soft);
                        let r = dx * (gm * f);
                        v.copy_from_slice(&[r[0], r[1], r[2]]);
                    }
                },
                runs,
            );
            for part in flat.chunks_exact(3 * ns) {
                for (a, r) in out.acc.iter_mut().zip(part.chunks_exact(3)) {
                    *a += V3::new(r[0], r[1], r[2]);
                }
            }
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

/// Every sink's pull on live gas particle `i` (acceleration, potential, the time-step
/// criterion max G M/r³) and its reaction added to `react`, the sinks in order.
#[allow(clippy::too_many_arguments)]
#[inline]
fn gas_one(
    p: &Particles,
    sinks: &[Sink],
    g: f64,
    i: usize,
    a: &mut V3,
    ph: &mut f64,
    fonr: &mut f64,
    react: &mut [V3],
) {
    for (s, r) in sinks.iter().zip(react.iter_mut()) {
        let dx = p.pos[i] - s.pos;
        let (f, pot) = kernel(dx.norm(), s.h_soft);
        *a -= dx * (g * s.mass * f);
        *ph += g * s.mass * pot;
        *fonr = fonr.max(g * s.mass * f);
        *r += dx * (g * p.mass(i) * f);
    }
}

/// [`gas_one`] for four consecutive particles at once, one per lane (the pair's √ and ÷
/// four at a time), each lane computing exactly what [`gas_one`] does for its particle and
/// the reactions added in particle order: the same bits. Lanes of particles that are not live
/// gas are left as they are; a sink whose softening reaches a lane takes the scalar kernel.
#[allow(clippy::too_many_arguments)]
#[inline]
fn gas_lanes(
    p: &Particles,
    sinks: &[Sink],
    g: f64,
    idx: [usize; LANES],
    a: &mut [V3],
    ph: &mut [f64],
    fonr: &mut [f64],
    react: &mut [V3],
) {
    let live: [bool; LANES] = std::array::from_fn(|l| p.is_live_gas(idx[l]));
    if !live.iter().any(|&x| x) {
        return;
    }
    let x = [0, 1, 2].map(|d| F4::from_fn(|l| p.pos[idx[l]][d]));
    let gm: [f64; LANES] = std::array::from_fn(|l| g * p.mass(idx[l]));
    let mut ax = [0, 1, 2].map(|d| F4::from_fn(|l| a[l][d]));
    let mut phv = F4::from_fn(|l| ph[l]);
    let mut fv = F4::from_fn(|l| fonr[l]);
    for (s, r) in sinks.iter().zip(react.iter_mut()) {
        let dx = [0, 1, 2].map(|d| x[d] - s.pos[d]);
        let rr = (dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2]).sqrt();
        let soft = s.h_soft > 0.0 && rr.lt(F4::splat(2.0 * s.h_soft)).any();
        let (f, pot) = if soft {
            let rl = rr.to_array();
            let k: [(f64, f64); LANES] = std::array::from_fn(|l| kernel(rl[l], s.h_soft));
            (F4::from_fn(|l| k[l].0), F4::from_fn(|l| k[l].1))
        } else {
            let ri = 1.0 / rr;
            (ri * ri * ri, -ri)
        };
        let gms = g * s.mass;
        let w = gms * f;
        for d in 0..3 {
            ax[d] -= dx[d] * w;
        }
        phv += gms * pot;
        let fl = f.to_array();
        let fo = fv.to_array();
        fv = F4::from_fn(|l| fo[l].max(gms * fl[l]));
        let dxa = dx.map(|v| v.to_array());
        for l in 0..LANES {
            if live[l] {
                let w = gm[l] * fl[l];
                *r += V3::new(dxa[0][l] * w, dxa[1][l] * w, dxa[2][l] * w);
            }
        }
    }
    let (axa, aya, aza) = (ax[0].to_array(), ax[1].to_array(), ax[2].to_array());
    let (pha, fva) = (phv.to_array(), fv.to_array());
    for l in 0..LANES {
        if live[l] {
            a[l] = V3::new(axa[l], aya[l], aza[l]);
            ph[l] = pha[l];
            fonr[l] = fva[l];
        }
    }
}

/// The sink time-step limit (Phantom's C_force/√(max G M/r³), Price et al. 2018 eq. 78) over gas
/// particles and between sinks.
pub fn sink_timestep(
    sinks: &[Sink],
    fmax_gas: f64,
    g: f64,
    h_soft_sinksink: f64,
    c_force: f64,
) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::{IBOUNDARY, IGAS};
    use crate::rng::XorShift;

    /// The four-lane pass gives the scalar loop's bits: sinks with and without softening
    /// (some particles inside 2 h_soft), accreted and boundary particles among the lanes, a
    /// count that is not a multiple of four.
    #[test]
    fn lanes_match_the_scalar_loop_bit_for_bit() {
        let mut rng = XorShift(0x5EED_1234_ABCD_0001);
        let mut p = Particles::default();
        p.massoftype[0] = 1e-3;
        p.massoftype[2] = 2e-3;
        let n = 4 * 1000 + 3;
        for i in 0..n {
            let x = V3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 2.0
                - V3::new(1.0, 1.0, 1.0);
            let h = if i % 37 == 5 { -0.01 } else { 0.01 };
            p.push(
                x,
                V3::zeros(),
                h,
                if i % 101 == 7 { IBOUNDARY } else { IGAS },
            );
        }
        let sink = |x: [f64; 3], m: f64, hs: f64| Sink {
            pos: V3::new(x[0], x[1], x[2]),
            mass: m,
            h_acc: 0.01,
            h_soft: hs,
            ..Default::default()
        };
        let sinks = [
            sink([0.1, -0.2, 0.3], 0.5, 0.0),
            sink([-0.4, 0.4, 0.0], 0.2, 0.3),
            sink([0.7, 0.1, -0.6], 0.05, 0.05),
        ];
        let g = 0.7;
        let (mut acc, mut phi) = (vec![V3::new(1e-3, 0.0, -2e-3); n], vec![0.25; n]);
        let (acc0, phi0) = (acc.clone(), phi.clone());
        let mut out = SinkField::default();
        sink_gravity(&p, &sinks, g, 0.0, &mut acc, &mut phi, &mut out, None);
        // the reference: the scalar loop over every particle, in the same chunks
        let (mut ra, mut rp, mut rf) = (acc0, phi0, vec![0.0; n]);
        let mut react = vec![V3::zeros(); sinks.len()];
        let mut total = vec![V3::zeros(); sinks.len()];
        for i in 0..n {
            if i % 4096 == 0 && i > 0 {
                total.iter_mut().zip(&react).for_each(|(t, r)| *t += r);
                react.iter_mut().for_each(|r| *r = V3::zeros());
            }
            if p.is_live_gas(i) {
                gas_one(
                    &p, &sinks, g, i, &mut ra[i], &mut rp[i], &mut rf[i], &mut react,
                );
            }
        }
        total.iter_mut().zip(&react).for_each(|(t, r)| *t += r);
        let bits = |v: &V3| [v[0].to_bits(), v[1].to_bits(), v[2].to_bits()];
        for i in 0..n {
            assert_eq!(bits(&acc[i]), bits(&ra[i]), "acceleration of {i}");
            assert_eq!(phi[i].to_bits(), rp[i].to_bits(), "potential of {i}");
            assert_eq!(out.fonr[i].to_bits(), rf[i].to_bits(), "G M/r³ of {i}");
        }
        for (k, t) in total.iter().enumerate() {
            assert_eq!(bits(&(t + out.fss[k])), bits(&out.acc[k]), "sink {k}");
        }
        // some particles were inside a softening length, and the dead ones were left alone
        assert!((0..n).any(|i| (p.pos[i] - sinks[1].pos).norm() < 0.6 && p.is_live_gas(i)));
        assert_eq!(acc[5], V3::new(1e-3, 0.0, -2e-3));
        assert_eq!(acc[7], V3::new(1e-3, 0.0, -2e-3));
    }
}
