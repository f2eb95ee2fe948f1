//! Accretion of gas onto sinks (Bate et al. 1995 §2.2; Phantom's `ptmass_accrete`): a gas
//! particle inside `f_acc·h_acc` of a sink is accreted unconditionally; inside `h_acc` it is
//! accreted when it is bound to the sink, its specific angular momentum about the sink is below
//! that of a circular orbit at h_acc, and it is more bound to this sink than to any other.
//! The sink takes the particle's mass, momentum and angular momentum exactly: its position and
//! velocity move to the centre of mass of the two, and the orbital angular momentum the merge
//! removes goes into the sink's spin. The particle is marked accreted (negative h).

use super::SinkParams;
use crate::particles::{Particles, Sink, V3};
use crate::tree::Tree;
use crate::tree::query::candidates;
use rayon::prelude::*;

/// Velocities the merge acts on. In the middle of a kick–drift–kick step the conserved
/// velocities are the half-step ones (`vh`), while the criteria use the predicted full-step
/// velocities (`p.vel` and `sink.vel`); at a synchronised time both are the same.
pub struct MergeVel<'a> {
    pub gas_vh: &'a [V3],
    pub sink_vh: &'a mut [V3],
}

/// Which sink (if any) particle `i` falls onto.
fn target(p: &Particles, i: usize, sinks: &[Sink], g: f64, f_acc: f64) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (k, s) in sinks.iter().enumerate() {
        let dx = p.pos[i] - s.pos;
        let r2 = dx.norm_squared();
        let hacc2 = s.h_acc * s.h_acc;
        if r2 >= hacc2 {
            continue;
        }
        let dv = p.vel[i] - s.vel;
        let r = r2.sqrt();
        // specific energy of the pair's relative orbit
        let e = 0.5 * dv.norm_squared() - g * (s.mass + p.mass(i)) / r;
        let inside = r2 < f_acc * f_acc * hacc2;
        if !inside {
            if e >= 0.0 {
                continue;
            }
            let l2 = dx.cross(&dv).norm_squared();
            if l2 >= g * s.mass * s.h_acc {
                continue;
            }
        }
        // unconditional ones rank before any bound-only candidate; then the most bound
        let key = if inside { e - 1e300 } else { e };
        if best.is_none_or(|(_, b)| key < b) {
            best = Some((k, key));
        }
    }
    best.map(|b| b.0)
}

/// A particle that falls onto a sink, with what the merge takes of it (plain data, so that
/// a distributed run can send it to every rank).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct Hit {
    /// The particle (its index among the local ones, or in the global order when sent).
    pub i: u64,
    pub sink: u64,
    pub m: f64,
    pub pos: [f64; 3],
    /// Its predicted and its half-step velocity.
    pub vel: [f64; 3],
    pub vh: [f64; 3],
}

/// Accrete gas onto the sinks; returns how many particles were accreted. `tree` must hold the
/// particles (any refit will do: candidates are checked by exact distance).
pub fn accrete(
    p: &mut Particles,
    sinks: &mut [Sink],
    mv: MergeVel<'_>,
    tree: &Tree,
    dom: &crate::boundary::Domain,
    g: f64,
    sp: &SinkParams,
) -> usize {
    let hits = hits(p, sinks, mv.gas_vh, tree, dom, g, sp, 0..p.len());
    merge(sinks, mv.sink_vh, &hits);
    for h in &hits {
        let i = h.i as usize;
        p.h[i] = -p.h[i].abs();
    }
    hits.len()
}

/// The particles among `own` that fall onto a sink, in particle order, each decided once
/// against the sinks as they are (read-only, parallel).
#[allow(clippy::too_many_arguments)]
pub fn hits(
    p: &Particles,
    sinks: &[Sink],
    gas_vh: &[V3],
    tree: &Tree,
    dom: &crate::boundary::Domain,
    g: f64,
    sp: &SinkParams,
    own: std::ops::Range<usize>,
) -> Vec<Hit> {
    if sinks.is_empty() {
        return Vec::new();
    }
    // gather candidates near each sink, then decide each particle once
    let mut near: Vec<u32> = Vec::new();
    let mut stack = Vec::new();
    let mut out = Vec::new();
    for s in sinks.iter() {
        let c = [s.pos[0], s.pos[1], s.pos[2]];
        candidates(tree, dom, &c, &[0.0; 3], s.h_acc, 0.0, &mut stack, &mut out);
        near.extend(out.iter().copied().filter(|&i| own.contains(&(i as usize))));
    }
    near.sort_unstable();
    near.dedup();
    near.par_iter()
        .filter_map(|&i| {
            let i = i as usize;
            if !p.is_live_gas(i) {
                return None;
            }
            let k = target(p, i, sinks, g, sp.f_acc)?;
            let v3 = |v: V3| [v[0], v[1], v[2]];
            Some(Hit {
                i: i as u64,
                sink: k as u64,
                m: p.mass(i),
                pos: v3(p.pos[i]),
                vel: v3(p.vel[i]),
                vh: v3(gas_vh[i]),
            })
        })
        .collect()
}

/// Merge the `hits` into their sinks, in their order (so that the result does not depend on
/// the thread count, nor on the ranks): mass, momentum and angular momentum kept exactly.
pub fn merge(sinks: &mut [Sink], sink_vh: &mut [V3], hits: &[Hit]) {
    for h in hits {
        let k = h.sink as usize;
        let (m, pos, vel, vh_p) = (h.m, V3::from(h.pos), V3::from(h.vel), V3::from(h.vh));
        let s = &mut sinks[k];
        let mt = s.mass + m;
        let vh_s = sink_vh[k];
        let l_before = s.pos.cross(&vh_s) * s.mass + pos.cross(&vh_p) * m;
        let x = (s.pos * s.mass + pos * m) / mt;
        let vh = (vh_s * s.mass + vh_p * m) / mt;
        s.vel = (s.vel * s.mass + vel * m) / mt;
        s.pos = x;
        s.mass = mt;
        s.maccreted += m;
        sink_vh[k] = vh;
        s.spin += l_before - x.cross(&vh) * mt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::IGAS;

    /// Mass, momentum and angular momentum (orbital + spin) are conserved by accretion.
    #[test]
    fn accretion_conserves_mass_momentum_and_angular_momentum() {
        let mut p = Particles::default();
        p.massoftype[0] = 1e-3;
        let mut rng = crate::rng::XorShift(7);
        for _ in 0..200 {
            let x = V3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 0.2
                - V3::new(0.1, 0.1, 0.1)
                + V3::new(1.0, 2.0, -0.5);
            let v = V3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 0.1;
            p.push(x, v, 0.01, IGAS);
        }
        let mut sinks = vec![Sink {
            pos: V3::new(1.0, 2.0, -0.5),
            vel: V3::new(0.3, -0.2, 0.1),
            mass: 1.0,
            h_acc: 0.1,
            spin: V3::new(1e-3, 0.0, 2e-3),
            ..Default::default()
        }];
        let totals = |p: &Particles, s: &[Sink]| {
            let mut m = 0.0;
            let mut mom = V3::zeros();
            let mut l = V3::zeros();
            for i in 0..p.len() {
                if p.h[i] > 0.0 {
                    m += p.mass(i);
                    mom += p.vel[i] * p.mass(i);
                    l += p.pos[i].cross(&p.vel[i]) * p.mass(i);
                }
            }
            for s in s {
                m += s.mass;
                mom += s.vel * s.mass;
                l += s.pos.cross(&s.vel) * s.mass + s.spin;
            }
            (m, mom, l)
        };
        let (m0, p0, l0) = totals(&p, &sinks);
        let (tree, order) = Tree::build(&p.pos);
        p.permute(&order);
        let mut tree = tree;
        tree.refit(&p.pos, &p.h);
        let vh = p.vel.clone();
        let mut svh = vec![sinks[0].vel];
        let sp = SinkParams {
            create: false,
            rho_crit: 0.0,
            h_acc: 0.1,
            r_crit: 0.2,
            f_acc: 0.8,
            h_soft_sinkgas: 0.0,
            h_soft_sinksink: 0.0,
            debug: false,
        };
        let n = accrete(
            &mut p,
            &mut sinks,
            MergeVel {
                gas_vh: &vh,
                sink_vh: &mut svh,
            },
            &tree,
            &crate::boundary::Domain::open(),
            1.0,
            &sp,
        );
        assert!(n > 10, "only {n} accreted");
        let (m1, p1, l1) = totals(&p, &sinks);
        assert!((m1 - m0).abs() <= 1e-12 * m0);
        assert!((p1 - p0).norm() <= 1e-12 * p0.norm());
        assert!((l1 - l0).norm() <= 1e-12 * l0.norm(), "{l0} {l1}");
        assert_eq!(svh[0], sinks[0].vel);
    }
}
