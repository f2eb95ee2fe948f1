//! The one pass over every particle at the start of an individual-timestep substep, leaf by
//! leaf (a tree leaf's particles are contiguous). For each particle: its drift (unless
//! drift_with_sinks made it), the velocity and u the forces see, predicted to now, whether its
//! step ends now, α relaxed and h predicted from ∇·v (as [`Engine::predict`] does for a global
//! step), and for one not on the substep ρ from that h with the P, c_s and α_loc the EOS gives
//! it (it has no density pass). For each leaf: its box and h_max (the tree's refit) and whether
//! it holds an active particle; then the nodes above the leaves.
//!
//! These were five loops over all N (drift, the leaves' flags, α, h, the EOS; then the refit)
//! and on a sparse substep they are most of what it costs beyond its active particles. They are
//! memory-bound — on a busy host they were the first to slow, four times over — so they read
//! and write each particle's data once here, while it is in cache.

use super::Engine;
use super::individual::period;
use crate::hydro::switch::{alpha_loc_of, relaxed};
use crate::parallel::DisjointSlice;
use crate::params::Params;
use crate::particles::{IGAS, live_gas};
use crate::physics::Physics;
use crate::state::State;
use crate::tree::{ActiveSet, LEAF_SIZE};
use rayon::prelude::*;

/// Where a substep's sweep goes: to time `t` (tick `tick` of the block), a substep of length
/// `ds`, with the drift made here unless the sinks' substeps made it.
pub(super) struct To {
    pub t: f64,
    pub tick: u64,
    pub ds: f64,
    pub drift: bool,
}

/// What one leaf's particles give: box, h_max, whether any is active, how many are live.
pub(super) type LeafOut = ([f64; 3], [f64; 3], f64, bool, usize);

impl Engine {
    /// The sweep (module docs) into `set` (its mask, node flags and list) and the tree; returns
    /// the number of live particles. Without self.dist only (one rank): the refit it makes is
    /// then the one the density pass would start with.
    pub(super) fn sweep(
        &mut self,
        st: &mut State,
        prm: &Params,
        ph: &Physics,
        to: To,
        set: &mut ActiveSet,
    ) -> usize {
        let To { t, tick, ds, drift } = to;
        let ind = self.ind.as_ref().expect("individual timesteps started");
        let p = &mut st.parts;
        let d = &mut st.derived;
        let n = p.len();
        let tree = &self.tree;
        assert_eq!(
            tree.nodes.first().map_or(0, |nd| nd.count as usize),
            n,
            "the tree holds every particle"
        );
        set.mask.resize(n, false);
        set.node.clear();
        set.node.resize(tree.nodes.len(), false);
        // α toward α_loc (the switch), h from ∇·v: as Engine::predict
        let relax = ph.switch && d.alphaloc.len() == n && p.alpha.len() == n;
        let grow = d.divv.len() == n;
        let with_rho = grow && d.rho.len() == n;
        // the EOS and α_loc of those not on the substep, where there is a last pass's to keep
        // the arrays' lengths (else after_density does every particle)
        let src = &self.dens.switch_src;
        let rest = with_rho
            && self.dist.is_none()
            && d.pressure.len() == n
            && d.cs.len() == n
            && (!ph.switch || (d.alphaloc.len() == n && src.len() == n));
        let (m_gas, hfact) = (p.massoftype[IGAS as usize - 1], st.hfact);
        let (avdecay, amin, amax) = (prm.avdecayconst, prm.alpha, prm.alphamax);
        let (eos, energy, switch, dom) = (&st.eos, ph.energy, ph.switch, &st.domain);
        let (twas, vhalf, uhalf, ibin) = (&ind.twas, &ind.vhalf, &ind.uhalf, &ind.ibin);
        let (itype, acc, dudt, divv) = (&p.itype, &d.acc, &d.dudt, &d.divv);
        let opos = DisjointSlice::new(&mut p.pos);
        let ovel = DisjointSlice::new(&mut p.vel);
        let ou = DisjointSlice::new(&mut p.u);
        let oal = DisjointSlice::new(&mut p.alpha);
        let oh = DisjointSlice::new(&mut p.h);
        let orho = DisjointSlice::new(&mut d.rho);
        let opr = DisjointSlice::new(&mut d.pressure);
        let ocs = DisjointSlice::new(&mut d.cs);
        let oaloc = DisjointSlice::new(&mut d.alphaloc);
        let omask = DisjointSlice::new(&mut set.mask);
        let nodes = &tree.nodes;
        let leaf = |k: &u32| -> LeafOut {
            let nd = &nodes[*k as usize];
            let r = nd.start as usize..(nd.start + nd.count) as usize;
            // SAFETY: the leaf's particles belong to it alone, and each leaf is one task
            let (x, v, al, h, mask) = unsafe {
                (
                    opos.slice_mut(r.clone()),
                    ovel.slice_mut(r.clone()),
                    oal.slice_mut(r.clone()),
                    oh.slice_mut(r.clone()),
                    omask.slice_mut(r.clone()),
                )
            };
            let it = &itype[r.clone()];
            let (vh, tw, ac, ib) = (
                &vhalf[r.clone()],
                &twas[r.clone()],
                &acc[r.clone()],
                &ibin[r.clone()],
            );
            let k = x.len();
            assert!(k <= LEAF_SIZE, "a leaf holds at most LEAF_SIZE particles");
            // in phases over the leaf's slices (its data stays in cache between them), so that
            // the arithmetic ones vectorise as the loops over all N did: first the drift, the
            // velocities and u predicted, who is active
            let (mut any, mut alive) = (false, 0);
            let mut live = [false; LEAF_SIZE];
            for j in 0..k {
                live[j] = live_gas(it[j], h[j]);
                if live[j] {
                    if drift {
                        // (as step::drift)
                        x[j] += vh[j] * ds;
                        dom.wrap(&mut x[j]);
                    }
                    v[j] = vh[j] + ac[j] * (t - tw[j]);
                }
                mask[j] = live[j] && tick.is_multiple_of(period(ib[j]));
                alive += live[j] as usize;
                any |= mask[j];
            }
            if energy {
                // SAFETY: as above
                let u = unsafe { ou.slice_mut(r.clone()) };
                let (uh, du) = (&uhalf[r.clone()], &dudt[r.clone()]);
                for j in 0..k {
                    if live[j] {
                        u[j] = uh[j] + du[j] * (t - tw[j]);
                    }
                }
            }
            // α toward α_loc, from the h it had (as Engine::predict)
            if relax {
                // SAFETY: as above
                let (aloc, cs) = unsafe { (oaloc.slice_mut(r.clone()), ocs.slice_mut(r.clone())) };
                for j in 0..k {
                    let rl = relaxed(al[j], aloc[j], cs[j], h[j], ds, avdecay);
                    al[j] = if h[j] > 0.0 { rl } else { al[j] };
                }
            }
            if grow {
                let dv = &divv[r.clone()];
                for j in 0..k {
                    h[j] = if live[j] {
                        h[j] * (1.0 + ds * dv[j] / 3.0)
                    } else {
                        h[j]
                    };
                }
            }
            if with_rho {
                // ρ of those not on the substep from their h (gas alone, all of one mass)
                // SAFETY: as above
                let rho = unsafe { orho.slice_mut(r.clone()) };
                for j in 0..k {
                    let from_h = m_gas * (hfact / h[j]).powi(3);
                    rho[j] = if live[j] && !mask[j] { from_h } else { rho[j] };
                }
                if rest {
                    // and their P, c_s, α_loc (the active ones' too, which the EOS after their
                    // density pass overwrites before anything reads them)
                    // SAFETY: as above
                    let (pr, cs) = unsafe { (opr.slice_mut(r.clone()), ocs.slice_mut(r.clone())) };
                    let u = if energy {
                        // SAFETY: as above (read only)
                        Some(&*unsafe { ou.slice_mut(r.clone()) })
                    } else {
                        None
                    };
                    eos.pressure_cs_into(rho, u, pr, cs);
                    if switch {
                        // SAFETY: as above
                        let aloc = unsafe { oaloc.slice_mut(r.clone()) };
                        let src = &src[r.clone()];
                        for j in 0..k {
                            aloc[j] = alpha_loc_of(src[j], h[j], cs[j], amin, amax);
                        }
                    }
                }
            }
            // the leaf's box and h_max (Tree::refit)
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            let mut hmax: f64 = 0.0;
            for j in 0..k {
                for c in 0..3 {
                    lo[c] = lo[c].min(x[j][c]);
                    hi[c] = hi[c].max(x[j][c]);
                }
                hmax = hmax.max(h[j].abs());
            }
            (lo, hi, hmax, any, alive)
        };
        let mut out = std::mem::take(&mut self.sweep_out);
        out.clear();
        out.par_extend(tree.leaves.par_iter().with_min_len(8).map(leaf));
        let alive = out.iter().map(|o| o.4).sum();
        let tree = &mut self.tree;
        for (&k, &(lo, hi, hmax, any, _)) in tree.leaves.iter().zip(&out) {
            let nd = &mut tree.nodes[k as usize];
            (nd.lo, nd.hi, nd.hmax) = (lo, hi, hmax);
            set.node[k as usize] = any;
        }
        self.sweep_out = out;
        tree.refit_above_leaves();
        set.finish(tree);
        self.rest_predicted = rest;
        self.refitted = self.dist.is_none();
        alive
    }
}
