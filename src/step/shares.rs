//! The passes' work split among ranks (src/ranks.rs): which particles this rank updates, and
//! the exchange of every rank's results after the density pass and after the forces, so that
//! each rank goes on with the same state as a run of one rank.

use super::Engine;
use crate::domains::comm::as_bytes_mut;
use crate::error::Result;
use crate::physics::Physics;
use crate::ranks::Group;
use crate::state::State;
use crate::timing::Pass;

/// Rebalance when the slowest rank took longer than the mean by more than this.
const REBALANCE_ABOVE: f64 = 0.05;
/// Seconds of a pass's work (the mean over ranks) to judge the balance over.
const MEASURE_OVER: f64 = 0.02;

/// The split's balance between ranks: where it cuts the running weight, and this rank's time
/// in the split passes since the last split (the exchanges and their waits left out).
/// Each of the two splits (the density pass; the forces with self-gravity) has its own.
#[derive(Default)]
pub struct Balance {
    cuts: [Vec<f64>; 2],
    busy: [f64; 2],
    since: Option<(usize, std::time::Instant)>,
    /// The leaves' weights of the last split (kept: one entry a leaf, every substep).
    weights: Vec<f64>,
    /// The slowest rank's time over the mean, − 1, at the last split (the larger of the two).
    pub imbalance: f64,
}

impl Balance {
    /// Judge split `k` on every rank's seconds in it since it was last judged (the same on
    /// every rank): the imbalance, and the cuts moved if the slowest rank is more than
    /// [`REBALANCE_ABOVE`] above the mean. False where there was too little work to judge
    /// (the seconds then go on adding up).
    fn judge(&mut self, k: usize, secs: &[f64]) -> bool {
        let r = secs.len();
        if self.cuts[k].len() != r + 1 {
            self.cuts[k] = (0..=r).map(|q| q as f64 / r as f64).collect();
        }
        let mean = secs.iter().sum::<f64>() / r as f64;
        // (judged over at least MEASURE_OVER of work: a substep of a few particles is
        // timed mostly by its noise, and each substep's active set is another)
        if mean < MEASURE_OVER {
            return false;
        }
        let over = secs.iter().fold(0.0, |m: f64, &t| m.max(t)) / mean - 1.0;
        self.imbalance = if k == 0 {
            over
        } else {
            self.imbalance.max(over)
        };
        if over > REBALANCE_ABOVE {
            // half way to the cuts that would have evened the time: the cost moves with
            // the particles and the active set, and a full step would chase the noise
            let to = crate::ranks::rebalanced(&self.cuts[k], secs);
            for (c, t) in self.cuts[k].iter_mut().zip(to) {
                *c += 0.5 * (t - *c);
            }
        }
        true
    }

    /// The cuts of the running weight for the next distributed build, from every rank's time
    /// in its passes (both splits' together: a distributed rank's share is the same for both)
    /// since the last build that judged them. Collective.
    pub(super) fn distributed_cuts(&mut self) -> Vec<f64> {
        let ranks = crate::ranks::world();
        self.clock_out();
        let all = ranks.gather(&[self.busy[0] + self.busy[1]]);
        if self.judge(0, &all) {
            self.busy = [0.0; 2];
        }
        self.cuts[0].clone()
    }

    pub(super) fn clock_in(&mut self, k: usize) {
        self.since = Some((k, std::time::Instant::now()));
    }
    /// End the timing of this rank's share of a pass (before anything that waits for the
    /// other ranks).
    pub(super) fn clock_out(&mut self) {
        if let Some((k, t)) = self.since.take() {
            self.busy[k] += t.elapsed().as_secs_f64();
        }
    }
}

impl Engine {
    /// This rank's shares of the particles the passes update (all, or the active set), one for
    /// the density pass and one for the forces: consecutive leaves, weighted by 1 + the neighbour count of the last density pass, cut
    /// where each rank's time over the last split would have been even (measured: every
    /// rank's seconds gathered to every rank, so all cut alike) once the slowest rank is more
    /// than [`REBALANCE_ABOVE`] above the mean. With one rank there is no share and the passes
    /// take the active set as it is.
    pub(super) fn share_out(&mut self, st: &State) {
        let ranks = crate::ranks::world();
        if ranks.size() == 1 {
            self.owned = [None, None];
            return;
        }
        if self.dist.is_some() {
            // (distributed: each rank's share is its own particles, balanced by the build)
            self.share_out_distributed();
            return;
        }
        let b = &mut self.balance;
        b.clock_out();
        let r = ranks.size();
        let all = ranks.gather(&b.busy);
        for k in 0..2 {
            let secs: Vec<f64> = (0..r).map(|q| all[2 * q + k]).collect();
            if b.judge(k, &secs) {
                b.busy[k] = 0.0;
            }
        }
        let n = st.parts.len();
        let tree = &self.tree;
        let nn = &self.dens.nneigh;
        let weight = |i: usize| 1.0 + nn.get(i).map_or(0.0, |&k| k as f64);
        // each leaf's weight: of all its particles, or of its active ones alone (walking the
        // active leaves and the active list, both in the tree's order, so that a substep with
        // few active costs little)
        let mut w = std::mem::take(&mut self.balance.weights);
        w.clear();
        w.resize(tree.leaves.len(), 0.0);
        match self.active.as_ref() {
            None => {
                for (wl, &k) in w.iter_mut().zip(&tree.leaves) {
                    let nd = &tree.nodes[k as usize];
                    *wl = (nd.start as usize..(nd.start + nd.count) as usize)
                        .map(weight)
                        .sum();
                }
            }
            Some(a) => {
                let (mut l, mut j) = (0, 0);
                for &k in &a.leaves {
                    while tree.leaves[l] != k {
                        l += 1;
                    }
                    let nd = &tree.nodes[k as usize];
                    let end = nd.start + nd.count;
                    while j < a.list.len() && a.list[j] < end {
                        w[l] += weight(a.list[j] as usize);
                        j += 1;
                    }
                }
            }
        }
        for k in 0..2 {
            let parts = ranks.split(tree, n, &w, &self.balance.cuts[k]);
            let mut set = self.owned[k].take().unwrap_or_default();
            let mine = parts[ranks.rank()].clone();
            match self.active.as_ref() {
                None => {
                    set.mask.clear();
                    set.mask.resize(n, false);
                    set.mask[mine].iter_mut().for_each(|m| *m = true);
                    set.mark_nodes(tree);
                }
                Some(a) => a.restrict(tree, mine, &mut set),
            }
            self.owned[k] = Some(set);
            self.shares[k] = parts;
        }
        self.balance.weights = w;
        self.balance.clock_in(0);
    }

    /// After the density pass: every rank's h, ρ, Ω, ∇·v, ∇×v, neighbour counts, ζ, velocity
    /// gradients and switch sources to every rank, and the tree's h_max refitted to them.
    pub(super) fn share_density(&mut self, st: &mut State) -> Result<()> {
        if self.owned[0].is_none() {
            return Ok(());
        }
        self.balance.clock_out();
        self.timers.start();
        let res = self.share_density_arrays(st);
        self.timers.stop(Pass::Exchange);
        self.balance.clock_in(1);
        res
    }

    fn share_density_arrays(&mut self, st: &mut State) -> Result<()> {
        if self.dist.is_some() {
            let (d, dn) = (&mut st.derived, &mut self.dens);
            let (mut nn, mut zeta, mut gradv, mut src) = (
                std::mem::take(&mut dn.nneigh),
                std::mem::take(&mut dn.zeta),
                std::mem::take(&mut dn.gradv),
                std::mem::take(&mut dn.switch_src),
            );
            self.refresh_halo(vec![
                as_bytes_mut(&mut st.parts.h),
                as_bytes_mut(&mut d.rho),
                as_bytes_mut(&mut d.omega),
                as_bytes_mut(&mut d.divv),
                as_bytes_mut(&mut d.curlv),
                as_bytes_mut(&mut nn),
                as_bytes_mut(&mut zeta),
                as_bytes_mut(&mut gradv),
                as_bytes_mut(&mut src),
            ]);
            let dn = &mut self.dens;
            (dn.nneigh, dn.zeta, dn.gradv, dn.switch_src) = (nn, zeta, gradv, src);
            self.refit_distributed(&st.parts.pos, &st.parts.h);
            return Ok(());
        }
        let (r, parts) = (crate::ranks::world(), &self.shares[0]);
        let d = &mut st.derived;
        let dn = &mut self.dens;
        let group = Group::default()
            .with(&mut st.parts.h)
            .with(&mut d.rho)
            .with(&mut d.omega)
            .with(&mut d.divv)
            .with(&mut d.curlv)
            .with(&mut dn.nneigh)
            .with(&mut dn.zeta)
            .with(&mut dn.gradv)
            .with(&mut dn.switch_src);
        // (with individual timesteps only the active particles' entries have changed)
        let only = self.active.as_ref().map(|a| &a.list[..]);
        r.share(group, parts, only)?;
        // the leaves' h_max of every rank's updated particles
        match &self.active {
            Some(a) => self.tree.refit_h(&st.parts.h, a),
            None => self.tree.refit(&st.parts.pos, &st.parts.h),
        }
        Ok(())
    }

    /// After the forces (hydro and self-gravity): accelerations, du/dt, signal speeds and
    /// potentials to every rank; with individual timesteps also the limiter's neighbour bins
    /// and the neighbours it flagged.
    pub(super) fn share_forces(&mut self, st: &mut State, ph: &Physics) -> Result<()> {
        if self.owned[1].is_none() {
            return Ok(());
        }
        self.balance.clock_out();
        self.timers.start();
        let res = self.share_force_arrays(st, ph);
        self.timers.stop(Pass::Exchange);
        // (the corrector's iterations on tolv call the forces again without a new split;
        // distributed, the time to the next build is every rank's alike and is left out)
        if self.dist.is_none() {
            self.balance.clock_in(1);
        }
        res
    }

    fn share_force_arrays(&mut self, st: &mut State, ph: &Physics) -> Result<()> {
        let n = st.parts.len();
        if self.dist.is_some() {
            // (du/dt and φ where the run has them: refresh_halo leaves out an array that is
            // not the length of the local particles)
            let d = &mut st.derived;
            self.refresh_halo(vec![
                as_bytes_mut(&mut d.acc),
                as_bytes_mut(&mut d.vsigmax),
                as_bytes_mut(&mut d.dudt),
                as_bytes_mut(&mut d.phi),
            ]);
            return Ok(());
        }
        let (r, parts) = (crate::ranks::world(), &self.shares[1]);
        let d = &mut st.derived;
        let mut group = Group::default().with(&mut d.acc).with(&mut d.vsigmax);
        if ph.energy {
            group = group.with(&mut d.dudt);
        }
        if d.phi.len() == n {
            group = group.with(&mut d.phi);
        }
        let limiter = self.ind.as_ref().is_some_and(|i| i.limiter);
        if limiter && self.fout.nbin.len() == n {
            group = group.with(&mut self.fout.nbin);
        }
        let only = self.active.as_ref().map(|a| &a.list[..]);
        r.share(group, parts, only)?;
        if limiter && let Some(ind) = &mut self.ind {
            ind.share_wake();
        }
        Ok(())
    }
}
