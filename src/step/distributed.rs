//! The distributed-memory step (issue 18): each rank holds its own particles — a contiguous
//! run of the one-rank tree order — and a halo of other ranks' particles its kernels reach,
//! all in global order, instead of every particle. At each rebuild the tree is built across
//! the ranks (src/domains/tree.rs: the one-rank tree, node for node), the particles move to
//! their new owners, and each rank's local tree and halo are made (src/domains/local.rs).
//! The passes then run over the own particles, as a rank's share of the replicated stage does,
//! reading the halo; after the density pass and after the forces the halo's entries are
//! refreshed from their owners. Sums over particles are made across the ranks with the
//! one-rank bits (src/domains/sums.rs), so every number is the one-rank run's.
//!
//! The halo is checked after each density pass: every search the pass made (each own leaf's
//! list, each particle's own search beyond it) must stay clear of the parts of other ranks'
//! trees not imported, and no h may have grown past the margin the halo was chosen with (the
//! force pass's reach is 2 max(h_a, h_b)). If either fails on any rank, the halo is chosen
//! again from the new h and the pass is redone from the same starting h: the same answer.
//!
//! Between the halo's choice and a density pass the particles drift (within a global step;
//! over many substeps of individual timesteps, whose tree is rebuilt only where every
//! particle is synchronised). The check allows for it ([`Engine::note_drift`]): with d_i the
//! distance an own particle i has moved since the choice and D the largest distance any live
//! particle of another rank has, a stub's particles lie within D of its box as chosen, and
//! the separation of i from a particle not imported has shrunk by at most d_i + D since the
//! choice, so every reach is tested with that slack. (Before 2026-12-22 the slack was 2 D'
//! for every particle, D' the largest distance any particle on any rank had moved: one fast
//! particle anywhere made every small-h particle's margin too thin.)
//!
//! It serves both integrators, every scene (on individual timesteps when asked:
//! src/simulation.rs). With individual timesteps the integrator's own per-particle arrays
//! (bins, half-step velocities and u, their times) and the density pass's results kept by the
//! particles not updated go with the particles at each rebuild and halo choice, and after each
//! pass and each substep's kicks only the entries of the particles updated are sent to the
//! halos that hold them; the gravity's essential tree is gathered for the active particles.

use super::Engine;
use crate::domains::local::Local;
use crate::domains::sums::chunk_sums_across;
use crate::domains::tree::{Distributed, build};
use crate::energies::{Over, Whole};
use crate::particles::V3;
use crate::ranks::Ranks;
use crate::state::{EachArray, State};
use crate::tree::Tree;
use std::ops::Range;

/// Margin for h to grow, between a halo's choice and the forces, that the halo covers (and,
/// between the choices, for the particles to drift), on the global step: its halo is chosen
/// anew at every step's rebuild.
const GROW: f64 = 1.3;

/// [`GROW`] with individual timesteps, whose halo must last from one rebuild (where every
/// particle is synchronised) over many substeps of drift: a wider margin imports more but is
/// chosen again less often. On 2 ranks, 1.3 against 1.5: the lab run from Phantom's dump 358
/// against 155 choices and 7.4 against 6.1×10⁵ bytes a substep; Sedov at 98 400 particles 41
/// against 26 (3.7–3.9 against 3.7×10⁵ bytes); Evrard at 30 025 65 against 43 (1.77 against
/// 1.66×10⁶); the wall times alike within the VM's noise.
const GROW_IND: f64 = 1.5;

/// What [`Engine::halo_held`] found of a density pass, on every rank alike.
#[derive(Clone, Copy, PartialEq, Debug)]
pub enum Halo {
    /// Every search was held, and the new h's reach too.
    Held,
    /// Every search was held (the pass's results stand), but the forces' reach from the new
    /// h passes the halo: to be chosen again from it, the pass kept.
    Narrow,
    /// Some search may have missed a particle: the halo to be chosen again and the pass
    /// redone.
    Short,
}

/// A rank's part of a distributed run.
pub struct Dist {
    build: Distributed,
    local: Local,
    /// Every rank's particles' global range.
    ranges: Vec<Range<u64>>,
    /// The own particles' h the halo was chosen for.
    h_chosen: Vec<f64>,
    /// The local tree's stubs (index, node): kept through refits, which know nothing of them.
    stubs: Vec<(u32, crate::tree::Node)>,
    /// Where each rank's particles are among the local ones.
    blocks: Vec<Range<usize>>,
    /// The own particles' positions at the halo's choice.
    x_chosen: Vec<V3>,
    /// How far each own particle has moved since the halo's choice (0 where accreted).
    moved: Vec<f64>,
    /// The largest distance a live particle of another rank has moved since the choice.
    drift: f64,
    /// The kernel's support radius in h.
    radkern: f64,
    /// The margin the halo was chosen with ([`GROW`], [`GROW_IND`]).
    grow: f64,
    /// Individual timesteps: what each substep's essential tree asked of each rank, by the
    /// substep's shortest bin ending ([`crate::domains::gravity::Essential::asked`]); kept
    /// until the tree is built again.
    asked: std::collections::HashMap<u32, Vec<Vec<u32>>>,
}

impl Dist {
    /// This rank's own particles among its local ones.
    pub fn own(&self) -> Range<usize> {
        self.local.own.clone()
    }
    /// Particles on all ranks.
    pub fn n_total(&self) -> usize {
        self.build.n_total as usize
    }
    /// Local particle k's place in the global (one-rank) order.
    pub fn global(&self, k: usize) -> u64 {
        self.local.gidx[k]
    }
    /// The local particle at place `g` of the global order, if this rank holds it.
    pub fn local_of(&self, g: u64) -> Option<usize> {
        self.local.gidx.binary_search(&g).ok()
    }

    /// Whether a density pass starting from the local particles' `h` would search past the
    /// halo from some own leaf: its list, R × ENLARGE × h, beyond R × GROW × the chosen h_max
    /// of the particle's fine node less the drift (the particle's own, and that of the
    /// particles not imported).
    fn lists_out_of_reach(&self, h: &[f64]) -> bool {
        let enlarge = crate::hydro::density::ENLARGE;
        // (an accreted particle, h < 0, neither searches nor is found; the reach of its
        // search was judged from its fine node's h_max, at least its own h)
        self.own()
            .zip(&self.local.fine_hmax)
            .zip(&self.moved)
            .any(|((i, &h0), &di)| {
                h[i] > 0.0 && self.short_by(self.radkern * enlarge * h[i], di, h0)
            })
    }

    /// Whether a reach `r` around an own particle that has moved by `moved` since the
    /// choice, with h `h0` then, may come within reach of a particle not imported: beyond
    /// R × GROW × h0 less the slack of both.
    fn short_by(&self, r: f64, moved: f64, h0: f64) -> bool {
        r + moved + self.drift > self.radkern * self.grow * h0.abs()
    }

    /// The halo's entries of these arrays (as [`Engine::refresh_halo`]'s, every rank passing
    /// the same) of the own particles `changed` (by local index) from their owners. Collective.
    pub(super) fn refresh_some(
        &self,
        arrays: &mut [(&mut [u8], usize)],
        changed: impl Fn(usize) -> bool,
    ) {
        self.local
            .refresh_some(ranks(), &self.blocks, arrays, changed);
    }

    /// Each rank's flags on the halo (the limiter's wake flags its force pass set) to their
    /// owners, the largest kept; the halo's are then cleared. Collective.
    pub(super) fn gather_flags(&self, flags: &mut [u8]) {
        self.local.reverse_max_u8(ranks(), &self.blocks, flags);
        let own = self.own();
        flags[..own.start].fill(0);
        flags[own.end..].fill(0);
    }

    /// The least of every rank's (dt, local particle, criterion), ties to the particle first
    /// in the global order, as one rank's minimum (collective); the particle is
    /// `usize::MAX` where it is not local.
    pub fn least_dt(&self, mine: (f64, usize, &'static str)) -> (f64, usize, &'static str) {
        const WHY: [&str; 5] = ["none", "Courant", "force", "energy", "energy error"];
        let code = WHY.iter().position(|&w| w == mine.2).unwrap_or(0) as u64;
        let g = self.local.gidx.get(mine.1).copied().unwrap_or(u64::MAX);
        let rec = [mine.0.to_bits(), g, code];
        let all = crate::domains::comm::all_gather(ranks(), &[rec]);
        let best = all
            .iter()
            .min_by(|a, b| {
                f64::from_bits(a[0])
                    .total_cmp(&f64::from_bits(b[0]))
                    .then(a[1].cmp(&b[1]))
            })
            .expect("a rank");
        let local = self
            .local
            .gidx
            .binary_search(&best[1])
            .unwrap_or(usize::MAX);
        (f64::from_bits(best[0]), local, WHY[best[2] as usize])
    }
}

fn ranks() -> &'static Ranks {
    crate::ranks::world()
}

/// Which per-particle arrays the run uses now: those with an entry for each local particle
/// on every rank (collective; the others are empty).
fn used_arrays(st: &mut State) -> Vec<bool> {
    let n_loc = st.parts.len() as u64;
    let mut probe = Probe(Vec::new());
    st.parts.each_array(&mut probe);
    st.derived.each_array(&mut probe);
    on_every_rank(probe.0.iter().map(|&l| l == n_loc))
}

/// Which of these per-array claims (an entry for each local particle) hold on every rank
/// (collective): the arrays a collective exchange may take, every rank taking the same.
fn on_every_rank(held: impl Iterator<Item = bool>) -> Vec<bool> {
    let mut k: Vec<u64> = held.map(u64::from).collect();
    k.push(1);
    crate::domains::comm::Collective::sum_u64(ranks(), &mut k);
    let all = k.pop().expect("the rank count");
    k.into_iter().map(|u| u == all).collect()
}

/// Each array's length into a list, to decide which are used.
struct Probe(Vec<u64>);
impl EachArray for Probe {
    fn each<T: Copy + Send + Sync>(&mut self, v: &mut Vec<T>) {
        self.0.push(v.len() as u64);
    }
}

/// What [`OnUsed`] does to each used array.
enum Op<'a> {
    /// Keep the entries of this range.
    Keep(Range<usize>),
    /// Move the entries to their new owners.
    Migrate(&'a Distributed),
    /// The own entries (this range of the array) with the halo around them (one exchange
    /// an array: all of them in one would hold every array's halo three times over in
    /// message buffers, the largest transient of a distributed step).
    Halo(&'a Local, Range<usize>),
}

/// For the tests: the halo checks (counted from 0 in the process) listed in
/// `SPH_TEST_RECHOOSE` (e.g. "3,7,n9") fail as if h had grown past the halo — a search
/// short, the pass to be redone, or with `n` the forces' reach alone, the pass kept — so
/// that a halo chosen again in the middle of a step can be tested against the one-rank bits.
fn forced_failure() -> Halo {
    use std::sync::OnceLock;
    use std::sync::atomic::{AtomicUsize, Ordering};
    static AT: OnceLock<Vec<(usize, Halo)>> = OnceLock::new();
    static CALLS: AtomicUsize = AtomicUsize::new(0);
    let at = AT.get_or_init(|| {
        std::env::var("SPH_TEST_RECHOOSE").map_or(Vec::new(), |v| {
            v.split(',')
                .filter_map(|x| {
                    let x = x.trim();
                    match x.strip_prefix('n') {
                        Some(k) => k.parse().ok().map(|k| (k, Halo::Narrow)),
                        None => x.parse().ok().map(|k| (k, Halo::Short)),
                    }
                })
                .collect()
        })
    });
    if at.is_empty() {
        return Halo::Held;
    }
    let k = CALLS.fetch_add(1, Ordering::Relaxed);
    at.iter().find(|a| a.0 == k).map_or(Halo::Held, |a| a.1)
}

/// [`Op`] on each array the run uses (`used`, in [`EachArray`] order: Particles then
/// Derived); the unused ones are emptied. Every op but `Keep` is collective, and every rank
/// visits the same arrays.
struct OnUsed<'a> {
    used: &'a [bool],
    k: usize,
    op: Op<'a>,
}

impl<'a> OnUsed<'a> {
    fn new(used: &'a [bool], op: Op<'a>) -> Self {
        OnUsed { used, k: 0, op }
    }
    fn state(mut self, st: &mut State) {
        st.parts.each_array(&mut self);
        st.derived.each_array(&mut self);
    }
}

impl EachArray for OnUsed<'_> {
    fn each<T: Copy + Send + Sync>(&mut self, v: &mut Vec<T>) {
        let used = self.used[self.k];
        self.k += 1;
        if !used {
            v.clear();
            return;
        }
        let c = ranks();
        *v = match &self.op {
            Op::Keep(r) => v[r.clone()].to_vec(),
            Op::Migrate(b) => b.migrate(c, v),
            Op::Halo(local, own) => local.halo(c, &v[own.clone()]),
        };
    }
}

impl Engine {
    /// Whether this run holds its particles distributed across the ranks.
    pub fn distributed(&self) -> bool {
        self.dist.is_some()
    }

    /// The distributed rebuild: the tree built across the ranks from the own particles (on
    /// the first call, the share of the dump each rank read, or an even run of a state every
    /// rank holds whole), the particles moved to their owners, the local tree and halo made.
    pub(super) fn rebuild_distributed(&mut self, st: &mut State, radkern: f64) {
        let c = ranks();
        let n_loc = st.parts.len();
        let (own, gidx): (Range<usize>, Vec<u64>) = match &self.dist {
            Some(d) => (d.own(), d.local.gidx[d.own()].to_vec()),
            // (each rank read its share of the dump)
            None if self.loaded.is_some() => {
                let r = self.loaded.take().expect("a share");
                (0..n_loc, r.collect())
            }
            None => {
                let (me, r) = (c.rank(), c.size());
                let own = n_loc * me / r..n_loc * (me + 1) / r;
                (own.clone(), (own.start as u64..own.end as u64).collect())
            }
        };
        let used = used_arrays(st);
        let carry = self.carried_used(n_loc);
        // the work: 1 + the neighbour count of the last density pass
        let nn = &self.dens.nneigh;
        let w: Vec<u64> = own
            .clone()
            .map(|i| 1 + nn.get(i).map_or(0, |&k| u64::from(k)))
            .collect();
        OnUsed::new(&used, Op::Keep(own.clone())).state(st);
        self.each_carried(&mut OnUsed::new(&carry, Op::Keep(own)));
        // (the units shared out where each rank's measured time would have been even)
        let cuts = self.balance.distributed_cuts();
        let b = build(c, &st.parts.pos, &gidx, &w, &cuts);
        OnUsed::new(&used, Op::Migrate(&b)).state(st);
        self.each_carried(&mut OnUsed::new(&carry, Op::Migrate(&b)));
        if self.ind.is_none() {
            self.dens = Default::default();
        } else {
            // (what the particles not updated keep was carried; the rest is the pass's)
            self.dens.h.clear();
            self.dens.searched.clear();
        }
        self.choose_halo(st, b, &used, &carry, &st.parts.h.clone(), radkern);
    }

    /// Make the local tree and halo of the own particles (`st` and the carried arrays holding
    /// them alone) from the build `b`, the halo's reach from `h_reach` (the own particles' h),
    /// and import every used array's halo entries (and the carried arrays', `carry`).
    fn choose_halo(
        &mut self,
        st: &mut State,
        b: Distributed,
        used: &[bool],
        carry: &[bool],
        h_reach: &[f64],
        radkern: f64,
    ) {
        let c = ranks();
        let n_own = b.n_local;
        let x_chosen = st.parts.pos.clone();
        let grow = if self.ind.is_some() { GROW_IND } else { GROW };
        let local = Local::build(c, &b, &st.parts.pos, h_reach, &st.domain, radkern, grow);
        OnUsed::new(used, Op::Halo(&local, 0..n_own)).state(st);
        self.each_carried(&mut OnUsed::new(carry, Op::Halo(&local, 0..n_own)));
        if let Some(ind) = &mut self.ind {
            ind.clear_wake(st.parts.len());
        }
        // every rank's run: its units', in rank order (a rank with none has an empty one)
        let mut ranges = Vec::with_capacity(c.size());
        let mut at = 0;
        for q in 0..c.size() as u32 {
            let units = b.units.iter().filter(|u| u.owner == q);
            let end = units.map(|u| u.start + u.count).max().unwrap_or(at);
            ranges.push(at..end);
            at = end;
        }
        // (and the leaves imported in part with none of their particles: no box of their own)
        let stubs = (0..local.stub.len())
            .filter(|&k| local.stub[k] || local.partial[k] && local.tree.nodes[k].count == 0)
            .map(|k| (k as u32, local.tree.nodes[k]))
            .collect();
        let mut local = local;
        self.tree = std::mem::take(&mut local.tree);
        let blocks = local.blocks(&ranges);
        self.dist = Some(Dist {
            build: b,
            local,
            ranges,
            h_chosen: h_reach.to_vec(),
            stubs,
            radkern,
            grow,
            blocks,
            x_chosen,
            moved: vec![0.0; n_own],
            drift: 0.0,
            asked: Default::default(),
        });
    }

    /// The arrays that go with the particles besides the state's, with individual timesteps:
    /// the integrator's per-particle ones, and what the density pass leaves to the particles
    /// not updated on a substep (their neighbour counts, ζ, velocity gradients and switch
    /// sources, the softening potential's part). (The global step recomputes them all.)
    fn each_carried(&mut self, f: &mut impl EachArray) {
        if let Some(ind) = &mut self.ind {
            ind.each_array(f);
            let d = &mut self.dens;
            f.each(&mut d.nneigh);
            f.each(&mut d.zeta);
            f.each(&mut d.gradv);
            f.each(&mut d.switch_src);
            f.each(&mut self.fout.dpot);
        }
    }

    /// Which of [`Engine::each_carried`]'s arrays hold an entry for each of the `n_loc` local
    /// particles on every rank (collective).
    fn carried_used(&mut self, n_loc: usize) -> Vec<bool> {
        let mut probe = Probe(Vec::new());
        self.each_carried(&mut probe);
        on_every_rank(probe.0.iter().map(|&l| l == n_loc as u64))
    }

    /// How far each own particle has moved since the halo's choice, and the largest distance
    /// a live particle of each other rank has (collective), for [`Engine::halo_held`]'s slack.
    pub(super) fn note_drift(&mut self, st: &State) {
        use rayon::prelude::*;
        let Some(d) = &mut self.dist else { return };
        let sep = st.domain.separator();
        let own = d.own();
        // (an accreted particle, h < 0, is nobody's neighbour: how far it goes is no matter)
        d.moved
            .par_iter_mut()
            .zip(&st.parts.pos[own.clone()])
            .zip(&st.parts.h[own])
            .zip(&d.x_chosen)
            .with_min_len(crate::parallel::SMALL_JOB)
            .for_each(|(((m, x), &h), x0)| {
                let s = sep.sep(x, x0);
                *m = if h > 0.0 {
                    (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt()
                } else {
                    0.0
                };
            });
        let mine = d.moved.par_iter().copied().reduce(|| 0.0, f64::max);
        // (every rank's largest, by one minimum-reduction of the negated values)
        let c = ranks();
        let mut each = vec![0.0; c.size()];
        each[c.rank()] = -mine;
        crate::domains::comm::Collective::min_f64(c, &mut each);
        d.drift = (0..c.size())
            .filter(|&q| q != c.rank())
            .fold(0.0, |m: f64, q| m.max(-each[q]));
    }

    /// The tree refitted to the local particles, its stubs kept as they came.
    pub(super) fn refit_distributed(&mut self, pos: &[V3], h: &[f64]) {
        let Some(d) = &self.dist else { return };
        restore_stubs(&mut self.tree, &d.stubs, pos, h);
    }

    /// Write the dump `make` makes of a state's particles (given the whole run's counts of
    /// each particle type, and which of the state's to take) to `path`, from every rank's own
    /// particles: rank 0 writes it, byte for byte the one-rank run's, each array coming to it
    /// a window at a time (src/domains/files.rs). Collective; the outcome is the same on every
    /// rank.
    pub fn write_dump_across(
        &self,
        st: &State,
        path: &std::path::Path,
        make: impl Fn(&State, [i64; 8], Range<usize>) -> crate::io::dump::Dump,
    ) -> crate::error::Result<()> {
        let d = self.dist.as_ref().expect("a distributed run");
        let c = ranks();
        // (the whole run's counts of each type: the header's, and which arrays it holds)
        let mut types = crate::io::snapshot::types_of(st, d.own()).map(|t| t as u64);
        crate::domains::comm::Collective::sum_u64(c, &mut types);
        let mut dump = make(st, types.map(|t| t as i64), d.own());
        let first = d.ranges[c.rank()].start as usize;
        let res = crate::io::atomic::write_with_collective(path, c.is_root(), |f| {
            crate::domains::files::write_across(
                c,
                &mut dump,
                first,
                crate::domains::files::WINDOW,
                f,
            )
            .unwrap_or_else(|m| Err(std::io::Error::other(m)))
        });
        c.agree(res)
    }

    /// A guard's outcome, the same on every rank when distributed (each checks its own
    /// particles and halo; replicated, every rank checks the same state).
    pub(super) fn agreed(&self, res: crate::error::Result<()>) -> crate::error::Result<()> {
        if self.dist.is_some() {
            ranks().agree(res)
        } else {
            res
        }
    }

    /// This rank's share: its own particles.
    pub(super) fn share_out_distributed(&mut self) {
        let Some(d) = &self.dist else { return };
        let n = d.local.gidx.len();
        let mut set = self.owned[0].take().unwrap_or_default();
        match &self.active {
            // (individual timesteps: the own particles on this substep)
            Some(a) => a.restrict(&self.tree, d.own(), &mut set),
            None => {
                set.mask.clear();
                set.mask.resize(n, false);
                set.mask[d.own()].iter_mut().for_each(|m| *m = true);
                set.mark_nodes(&self.tree);
            }
        }
        self.owned = [Some(set.clone()), Some(set)];
        self.balance.clock_in(0);
    }

    /// After a density pass: whether the halo held every search it made and covers the new
    /// h for the forces, on every rank (collective). `h_new` the pass's h (of the particles
    /// it updated; the others keep theirs), `searched` each particle's own search radius.
    /// Every reach is tested with the slack of the drift since the choice (the module's
    /// comment).
    pub(super) fn halo_held(&self, st: &State, h_new: &[f64], searched: &[f64]) -> Halo {
        let Some(d) = &self.dist else {
            return Halo::Held;
        };
        let own = d.own();
        let dom = &st.domain;
        let kern = d.radkern;
        let slack = d.drift;
        let updated = self.owned[0].as_ref();
        let tree = &self.tree;
        let mut stack = Vec::new();
        let mut short = false;
        // each own leaf's list (2 h_max × ENLARGE of the h the pass started from), checked
        // from the top down: a node whose box, with its own h_max's radius, reaches no stub
        // passes for every leaf below it (their boxes lie inside its box, their h_max below
        // its, and the gap between boxes only grows as a box shrinks, periodic or not)
        let mut nodes = if tree.nodes.is_empty() {
            vec![]
        } else {
            vec![0u32]
        };
        while let Some(k) = nodes.pop() {
            let nd = &tree.nodes[k as usize];
            let (s, e) = (nd.start as usize, (nd.start + nd.count) as usize);
            if nd.count == 0 || e <= own.start || s >= own.end || d.local.stub[k as usize] {
                continue;
            }
            // (a subtree with none of the particles the pass updated made no search)
            if updated.is_some_and(|u| !u.node_has(k as usize)) {
                continue;
            }
            let radius = kern * nd.hmax * crate::hydro::density::ENLARGE + slack;
            if !d
                .local
                .reaches_stub(tree, dom, &nd.centre(), &nd.half(), radius, 0.0, &mut stack)
            {
                continue;
            }
            if nd.is_leaf() {
                if own.contains(&s) {
                    short = true;
                    break;
                }
            } else {
                nodes.push(nd.right);
                nodes.push(k + 1);
            }
        }
        // the leaves' lists lie within the reach the halo was chosen for (R × GROW × the
        // chosen h_max of the fine node around them, src/domains/local.rs) while the pass
        // started from h within GROW / ENLARGE of the chosen h (it starts from the chosen h)
        // (less the drift of the particle and of those not imported: tested before the
        // pass, by halo_drifted_out, from the same h and drift; the halo was chosen again
        // there if it failed)
        debug_assert!(!d.lists_out_of_reach(&st.parts.h));
        if !short {
            for ((i, &h0), &di) in own.clone().zip(&d.local.fine_hmax).zip(&d.moved) {
                let r = searched.get(i).copied().unwrap_or(0.0);
                if r <= 0.0 {
                    // (no search of its own)
                    continue;
                }
                let x = [st.parts.pos[i][0], st.parts.pos[i][1], st.parts.pos[i][2]];
                // (within R × GROW × the chosen h_max of its fine node, less the drift,
                // everything was imported; a wider search may reach the unimported part of
                // a leaf imported in part)
                let held = if !d.short_by(r, di, h0) {
                    !d.local
                        .reaches_stub(tree, dom, &x, &[0.0; 3], r + slack, 0.0, &mut stack)
                } else {
                    !d.local.reaches_beyond_halo(tree, &x, r + slack, dom)
                };
                if !held {
                    short = true;
                    break;
                }
            }
        }
        // (the force pass's reach, R max(h_a, h_b), against the choice's R GROW h_chosen of
        // both: each rank tests its own, as the partner a search from another rank must
        // find, whose bound is its own chosen h)
        let grown = own
            .clone()
            .zip(&d.h_chosen)
            .zip(&d.moved)
            .any(|((i, &h0), &di)| {
                if st.parts.h[i] <= 0.0 {
                    // (accreted: no longer a partner)
                    return false;
                }
                let h = if updated.is_none_or(|u| u.has(i)) {
                    h_new[i]
                } else {
                    st.parts.h[i]
                };
                d.short_by(kern * h.abs(), di, h0)
            });
        let forced = forced_failure();
        let mut bad = [
            u64::from(short || forced == Halo::Short),
            u64::from(grown || forced == Halo::Narrow),
        ];
        crate::domains::comm::Collective::sum_u64(ranks(), &mut bad);
        match bad {
            [0, 0] => Halo::Held,
            [0, _] => Halo::Narrow,
            _ => Halo::Short,
        }
    }

    /// Before a density pass: whether the particles have drifted so far since the halo's
    /// choice that [`Engine::halo_held`] would fail whatever the pass did (a leaf's list from
    /// the h it starts from would reach past the halo), on any rank (collective). The halo is
    /// then chosen again first, and the pass made once.
    pub(super) fn halo_drifted_out(&self, st: &State) -> bool {
        let Some(d) = &self.dist else { return false };
        let out = d.lists_out_of_reach(&st.parts.h);
        let mut bad = [u64::from(out)];
        crate::domains::comm::Collective::sum_u64(ranks(), &mut bad);
        bad[0] > 0
    }

    /// Choose the halo again (after [`Engine::halo_held`] failed, or before a pass it would) with the own particles' h
    /// `h_start` restored for the pass to be redone, its reach from the larger of that and
    /// `h_new`.
    pub(super) fn rechoose_halo(&mut self, st: &mut State, h_new: &[f64]) {
        let Some(d) = self.dist.take() else { return };
        let own = d.own();
        let n_old = st.parts.len();
        // (of the particles the pass updated: the others' entries of h_new are not theirs)
        let updated = self.owned[0].as_ref().filter(|u| u.mask.len() == n_old);
        let reach: Vec<f64> = own
            .clone()
            .map(|i| {
                let h = st.parts.h[i].abs();
                if updated.is_none_or(|u| u.has(i)) {
                    h.max(h_new[i].abs())
                } else {
                    h
                }
            })
            .collect();
        let used = used_arrays(st);
        // the integrator's own per-particle arrays of the step under way (the half-step
        // velocities and u) go with the state's: the kicks before this pass made them on the
        // halo as on its owners, so the new halo's are its owners'. (Carried where every rank
        // holds them for its local particles: the exchange is collective. The corrector's v*
        // is not: it is set after the density pass, for the forces alone.)
        let carry = on_every_rank(
            [self.vhalf.len(), self.uhalf.len()]
                .map(|l| l == n_old)
                .into_iter(),
        );
        let vhalf = carry[0].then(|| self.vhalf[own.clone()].to_vec());
        let uhalf = carry[1].then(|| self.uhalf[own.clone()].to_vec());
        let carried = self.carried_used(n_old);
        OnUsed::new(&used, Op::Keep(own.clone())).state(st);
        self.each_carried(&mut OnUsed::new(&carried, Op::Keep(own)));
        self.halo_rechosen += 1;
        self.choose_halo(st, d.build, &used, &carried, &reach, d.radkern);
        if let Some(n) = &mut self.dist {
            // (the same tree: its requests stand)
            n.asked = d.asked;
        }
        // (individual timesteps: the substep's active set over the new local particles)
        if let (Some(ind), Some(set)) = (&self.ind, &mut self.active) {
            ind.mark_active(&st.parts, set);
            set.mark_nodes(&self.tree);
        }
        if let Some(d) = &mut self.dist {
            let c = ranks();
            if let Some(v) = vhalf {
                self.vhalf = d.local.halo(c, &v);
            }
            if let Some(u) = uhalf {
                self.uhalf = d.local.halo(c, &u);
            }
        }
    }

    /// The halo's entries of these arrays (local arrays' bytes with their entries' sizes,
    /// [`crate::domains::comm::as_bytes_mut`]) from their owners, of those the run uses (an
    /// entry for each local particle on every rank), in one exchange. Collective.
    /// With individual timesteps only the entries of the particles the passes updated go.
    pub(super) fn refresh_halo(&self, mut arrays: Vec<(&mut [u8], usize)>) {
        let Some(d) = &self.dist else { return };
        let n = d.local.gidx.len();
        let used = on_every_rank(arrays.iter().map(|(b, sz)| b.len() == n * sz));
        let mut used = used.into_iter();
        arrays.retain(|_| used.next().unwrap_or(false));
        match (&self.active, &self.owned[0]) {
            (Some(_), Some(set)) => d.refresh_some(&mut arrays, |k| set.has(k)),
            _ => d.local.refresh(ranks(), &mut arrays),
        }
    }

    /// The gravity walk's locally essential tree at the present positions, from the moments
    /// the density pass built over the local tree (src/domains/gravity.rs; collective).
    pub(super) fn essential_gravity(
        &mut self,
        p: &crate::particles::Particles,
        theta: f64,
    ) -> Option<crate::domains::gravity::Essential> {
        let d = self.dist.as_mut()?;
        let parts = (&d.build, &d.local, &self.tree);
        // (individual timesteps: for the own particles on this substep alone, with what the
        // last substep of the same bins asked for, over the same tree, asked for at once;
        // every rank's substep is of the same bins)
        let targets = self.active.as_ref().and(self.owned[1].as_ref());
        let level = self
            .ind
            .as_ref()
            .filter(|_| targets.is_some())
            .map(|i| i.level());
        let hint = level.map(|l| d.asked.remove(&l).unwrap_or_default());
        let c = ranks();
        let e = crate::domains::gravity::essential(
            c,
            parts,
            p,
            &self.gmom,
            theta,
            targets,
            hint.as_deref(),
        );
        if let Some(l) = level {
            d.asked.insert(l, e.asked.clone());
        }
        Some(e)
    }

    /// [`crate::energies::totals`] of the whole run (distributed: across the ranks).
    pub fn totals(&self, st: &State) -> crate::energies::Totals {
        match &self.dist {
            Some(d) => crate::energies::totals_over(st, &Across(d)),
            None => crate::energies::totals(st),
        }
    }

    /// [`crate::energies::census`] of the whole run (distributed: across the ranks).
    pub fn census(&self, st: &State, mu: f64, calc_erot: bool) -> crate::energies::Census {
        match &self.dist {
            Some(d) => crate::energies::census(st, mu, calc_erot, &Across(d)),
            None => crate::energies::census(st, mu, calc_erot, &Whole(st.parts.len())),
        }
    }

    /// The partial sums of `f` over every rank's own particles, in the one-rank order.
    pub fn sums_across<const K: usize>(
        &self,
        f: impl Fn(usize) -> [f64; K] + Sync,
    ) -> Option<Vec<[f64; K]>> {
        self.dist.as_ref().map(|d| Across(d).chunk_sums(f))
    }
}

/// Sums and extremes over every rank's own particles (collective).
pub(super) struct Across<'a>(pub(super) &'a Dist);

impl crate::sinks::gravity::GasSums for Across<'_> {
    fn own(&self) -> Range<usize> {
        self.0.own()
    }
    fn first(&self) -> u64 {
        self.0.ranges[ranks().rank()].start
    }
    fn run_sums(
        &self,
        width: usize,
        head: &dyn Fn(usize, &mut [f64]),
        runs: Vec<Vec<f64>>,
    ) -> Vec<f64> {
        crate::domains::sums::sums_across_runs(ranks(), &self.0.ranges, width, head, runs)
    }
}

impl Over for Across<'_> {
    fn range(&self) -> Range<usize> {
        self.0.own()
    }
    fn chunk_sums<const K: usize>(&self, f: impl Fn(usize) -> [f64; K] + Sync) -> Vec<[f64; K]> {
        let first = self.0.own().start;
        chunk_sums_across(ranks(), &self.0.ranges, |k| f(first + k))
    }
    fn max(&self, v: &mut [f64]) {
        v.iter_mut().for_each(|x| *x = -*x);
        crate::domains::comm::Collective::min_f64(ranks(), v);
        v.iter_mut().for_each(|x| *x = -*x);
    }
}

/// Refit `tree` to `pos`, `h`, keeping the stubs' boxes and h_max (a refit would empty them:
/// they hold no particles) and so their ancestors'.
fn restore_stubs(tree: &mut Tree, stubs: &[(u32, crate::tree::Node)], pos: &[V3], h: &[f64]) {
    tree.refit(pos, h);
    if stubs.is_empty() {
        return;
    }
    let nodes = &mut tree.nodes;
    for (k, nd) in stubs {
        let s = &mut nodes[*k as usize];
        (s.lo, s.hi, s.hmax) = (nd.lo, nd.hi, nd.hmax);
    }
    for k in (0..nodes.len()).rev() {
        if nodes[k].is_leaf() {
            continue;
        }
        let (l, r) = (nodes[k + 1], nodes[nodes[k].right as usize]);
        let nd = &mut nodes[k];
        for d in 0..3 {
            nd.lo[d] = l.lo[d].min(r.lo[d]);
            nd.hi[d] = l.hi[d].max(r.hi[d]);
        }
        nd.hmax = l.hmax.max(r.hmax);
    }
}
