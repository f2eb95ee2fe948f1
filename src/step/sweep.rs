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
use crate::tree::ActiveSet;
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
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            let (mut hmax, mut any, mut alive) = (0.0f64, false, 0);
            for i in nd.start as usize..(nd.start + nd.count) as usize {
                // SAFETY: particle i belongs to this leaf alone, and each leaf is one task
                unsafe {
                    let h0 = *oh.get(i);
                    let live = live_gas(itype[i], h0);
                    let mut x = *opos.get(i);
                    if live {
                        if drift {
                            // (as step::drift)
                            x += vhalf[i] * ds;
                            dom.wrap(&mut x);
                            opos.set(i, x);
                        }
                        ovel.set(i, vhalf[i] + acc[i] * (t - twas[i]));
                        if energy {
                            ou.set(i, uhalf[i] + dudt[i] * (t - twas[i]));
                        }
                    }
                    let active = live && tick.is_multiple_of(period(ibin[i]));
                    omask.set(i, active);
                    alive += live as usize;
                    any |= active;
                    if relax && h0 > 0.0 {
                        let (al, aloc, cs) = (*oal.get(i), *oaloc.get(i), *ocs.get(i));
                        oal.set(i, relaxed(al, aloc, cs, h0, ds, avdecay));
                    }
                    let mut h = h0;
                    if grow {
                        // (ρ, and the EOS after it, for gas alone, all of one mass)
                        if live {
                            h = h0 * (1.0 + ds * divv[i] / 3.0);
                            oh.set(i, h);
                            if with_rho && !active {
                                orho.set(i, m_gas * (hfact / h).powi(3));
                            }
                        }
                        if rest && !active {
                            let u = if energy { *ou.get(i) } else { 0.0 };
                            let (pr, cs) = eos.pressure_cs(*orho.get(i), u);
                            opr.set(i, pr);
                            ocs.set(i, cs);
                            if switch {
                                oaloc.set(i, alpha_loc_of(src[i], h, cs, amin, amax));
                            }
                        }
                    }
                    for c in 0..3 {
                        lo[c] = lo[c].min(x[c]);
                        hi[c] = hi[c].max(x[c]);
                    }
                    hmax = hmax.max(h.abs());
                }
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
