//! Individual timesteps (`ind_timesteps = T`): every particle on its own power-of-two step
//! dt_k = L / 2^k of the block length L (dtmax, or less where a dump or tmax comes first), as
//! Phantom's default build (physics.md "Individual timesteps"; Price et al. 2018 §2.3.4;
//! Saitoh & Makino 2009).
//!
//! Time inside a block is counted in ticks, 2^30 to the block, so "does bin k end its step now"
//! is an exact integer test and every bin is synchronised at the block's end, where dumps (and
//! restarts) happen. A substep goes from the current tick to the next one at which any
//! particle's step ends (the smallest bin in use). Each particle carries, as Phantom, the time
//! `twas` of the middle of its current step and its velocity there (`vhalf`, the half-kicked
//! one): it drifts with it; when its step ends it is kicked from `twas` to the end with its new
//! acceleration and on to the middle of its next step (the closing and opening half kicks of
//! KDK, each with the particle's own dt); in between, the velocity the forces see is predicted,
//! v = vhalf + (t − twas) a. Only the particles whose step ends get the density, force, switch
//! and gravity evaluation (the passes take an [`ActiveSet`]); the others keep theirs, with h,
//! and ρ from it, predicted from ∇·v and α relaxed as for every particle.
//!
//! Bins: a particle moves to a smaller step at the end of any of its steps, to a larger one a bin
//! at a time and only where that bin is synchronised. The limiter: an active particle's bin is at
//! least its neighbours' largest bin − 1, and a neighbour more than one bin longer than an
//! active particle is woken onto bin (that − 1): its step is cut to end at that bin's next
//! synchronisation, the kick up to the cut made with the force it had (Phantom's `twas` rule).
//! Sinks: their pull on the gas stays in substeps of each substep's drift; accretion there;
//! creation at the start of a substep with only the sinks' field recomputed after it (Phantom).
//! There are no velocity iterations on `tolv` here, as in Phantom's individual build; in
//! adiabatic runs the global step's energy-error limit has a per-particle form
//! (`ind_tol_energy`, which Phantom's individual build does not have).

use super::Engine;
use super::guard::{self, Stage};
use crate::domains::comm::as_bytes_mut;
use crate::error::{Error, Result};
use crate::hydro::force::Bins;
use crate::parallel::{CHUNK, DisjointSlice, SMALL_JOB};
use crate::params::Params;
use crate::particles::V3;
use crate::physics::Physics;
use crate::state::{EachArray, State, permute_per_particle};
use crate::timing::Pass;
use crate::tree::ActiveSet;
use rayon::prelude::*;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU8, Ordering};

/// The deepest bin: a step of L / 2^30.
pub const MAX_BIN: u8 = 30;
/// Ticks to a block.
const TICKS: u64 = 1 << MAX_BIN;

/// Ticks in a step of bin k.
#[inline]
fn period(k: u8) -> u64 {
    1 << (MAX_BIN - k)
}

/// A step of bin k ends at `tick`.
#[inline]
fn ends_at(tick: u64, k: u8) -> bool {
    tick.is_multiple_of(period(k))
}

/// dt_k = L / 2^k.
#[inline]
fn bin_dt(len: f64, k: u8) -> f64 {
    len / (1u64 << k) as f64
}

/// The bin for a particle whose criteria allow dt: the k with dt/2 ≤ dt_k < dt (Phantom's
/// get_newbin), 0 when dt exceeds the block; None when even bin [`MAX_BIN`] is too long.
fn bin_for(dt: f64, len: f64) -> Option<u8> {
    if dt >= len {
        return Some(0);
    }
    (1..=MAX_BIN).find(|&k| bin_dt(len, k) < dt)
}

/// Where the blocks of a run end: every dtmax, and at dumps and tmax if sooner.
#[derive(Clone, Copy, Debug)]
pub struct Stops {
    pub dtmax: f64,
    /// The next dump time, and the interval between dumps.
    pub tnext: f64,
    pub every: f64,
    pub tmax: f64,
}

impl Stops {
    /// The length of a block starting at t.
    fn block_len(&self, t: f64) -> f64 {
        let eps = 1e-12 * self.dtmax;
        let next = if self.tnext > t + eps {
            self.tnext
        } else {
            self.tnext + self.every
        };
        let len = self.dtmax.min(next - t);
        if self.tmax > t + eps {
            len.min(self.tmax - t)
        } else {
            len
        }
    }
}

/// Counts for the run's summary.
#[derive(Clone, Copy, Debug, Default)]
pub struct IndStats {
    pub substeps: u64,
    /// Particle updates (density and force evaluations of active particles).
    pub updates: u64,
    /// Live particles summed over substeps (for the mean active fraction).
    pub alive: u64,
    pub woken: u64,
}

/// What one substep did.
#[derive(Clone, Copy, Debug)]
pub struct Substep {
    pub ds: f64,
    pub active: usize,
    pub alive: usize,
    /// The bins in use after it (longest, shortest step).
    pub bins: (u8, u8),
    /// The criterion of the shortest step among the active particles.
    pub why: &'static str,
    /// The step ended a block: every particle is synchronised.
    pub synced: bool,
}

/// The integrator's per-particle and per-block state (held by the engine, reordered with the
/// particles).
#[derive(Default)]
pub struct IndSteps {
    pub ibin: Vec<u8>,
    wake: Vec<AtomicU8>,
    /// The particles the force pass flagged in `wake` (their flags to be cleared).
    flagged: Mutex<Vec<u32>>,
    twas: Vec<f64>,
    vhalf: Vec<V3>,
    uhalf: Vec<f64>,
    /// Start time, length and ticks done of the current block.
    t0: f64,
    len: f64,
    tick: u64,
    /// The shortest step in use.
    pub nbinmax: u8,
    /// The Saitoh–Makino limiter and waking (on; off only to show what they are for).
    pub limiter: bool,
    pub stats: IndStats,
    /// The active set's storage between substeps.
    spare: ActiveSet,
    /// ekin + etherm + |epot| at the last synchronised time: the scale of the energy-error
    /// limit (adiabatic runs).
    escale: f64,
    /// Storage of the energy-error limit between substeps (per active particle: |a|² at the
    /// start of its step, then the longest next step the limit allows).
    energy_cut: Vec<f64>,
    /// With self-gravity, the same particles' accelerations at the start of their steps (the
    /// limit's tidal term).
    acc_start: Vec<V3>,
    /// The tree was built at the current positions (just started): no rebuild needed.
    fresh_tree: bool,
}

impl IndSteps {
    /// The longest bin whose steps end at the current tick: the substep's bins are it and
    /// the shorter ones in use.
    pub fn level(&self) -> u32 {
        u32::from(MAX_BIN) - self.tick.trailing_zeros().min(u32::from(MAX_BIN))
    }

    pub fn new(limiter: bool) -> Self {
        IndSteps {
            limiter,
            ..Default::default()
        }
    }

    /// The bins for the force pass's limiter (None without it).
    pub fn bins(&self) -> Option<Bins<'_>> {
        self.limiter.then_some(Bins {
            ibin: &self.ibin,
            wake: &self.wake,
            flagged: &self.flagged,
        })
    }

    /// With several ranks: the neighbours each rank's force pass flagged for waking, to
    /// every rank (the largest flag of each), and the list of the flagged made anew from
    /// them in index order (the woken are visited one by one, each on its own, so the order
    /// does not matter).
    pub fn share_wake(&mut self) {
        // SAFETY: AtomicU8 has the in-memory representation of u8, and no pass is running
        let flags = unsafe {
            std::slice::from_raw_parts_mut(self.wake.as_mut_ptr().cast::<u8>(), self.wake.len())
        };
        crate::ranks::world().max_u8(flags);
        let f = self.flagged.get_mut().unwrap_or_else(|e| e.into_inner());
        f.clear();
        f.extend((0..flags.len() as u32).filter(|&i| flags[i as usize] > 0));
    }

    pub fn permute(&mut self, order: &[u32]) {
        permute_per_particle(&mut self.ibin, order);
        permute_per_particle(&mut self.twas, order);
        permute_per_particle(&mut self.vhalf, order);
        permute_per_particle(&mut self.uhalf, order);
        if self.wake.len() == order.len() {
            self.wake = order
                .iter()
                .map(|&k| AtomicU8::new(self.wake[k as usize].load(Ordering::Relaxed)))
                .collect();
        }
    }

    /// Every particle is at the end of a step (a block boundary).
    pub fn synced(&self) -> bool {
        self.tick == 0
    }

    fn time_at(&self, tick: u64) -> f64 {
        if tick == TICKS {
            self.t0 + self.len
        } else {
            self.t0 + self.len * (tick as f64 / TICKS as f64)
        }
    }

    /// Back to the start of the block with the same bins (benches: the same substep again).
    #[doc(hidden)]
    pub fn rewind_for_bench(&mut self) {
        self.tick = 0;
        self.fresh_tree = true;
        self.nbinmax = self.ibin.iter().copied().max().unwrap_or(0);
    }

    /// Its per-particle arrays (bins, the times and half-step velocities and u), for a
    /// distributed run's moves (the wake flags, zero between substeps, are made anew:
    /// [`IndSteps::clear_wake`]).
    pub(super) fn each_array(&mut self, f: &mut impl EachArray) {
        f.each(&mut self.ibin);
        f.each(&mut self.twas);
        f.each(&mut self.vhalf);
        f.each(&mut self.uhalf);
    }

    /// No particle flagged for waking, among `n`.
    pub(super) fn clear_wake(&mut self, n: usize) {
        self.wake = (0..n).map(|_| AtomicU8::new(0)).collect();
        self.flagged
            .get_mut()
            .unwrap_or_else(|e| e.into_inner())
            .clear();
    }

    /// The substep's active particles into `set.mask` (live gas whose bin ends its step at
    /// the current tick), as the substep's first pass marks them.
    pub(super) fn mark_active(&self, p: &crate::particles::Particles, set: &mut ActiveSet) {
        set.mask.clear();
        set.mask
            .extend((0..p.len()).map(|i| p.is_live_gas(i) && ends_at(self.tick, self.ibin[i])));
    }

    /// Each particle's current step, for the dump's `dt` array (Phantom's).
    pub fn steps(&self) -> Vec<f64> {
        self.ibin.iter().map(|&k| bin_dt(self.len, k)).collect()
    }
}

impl Engine {
    /// Put every particle on a bin at a synchronised time, with the derivatives current: from
    /// the dump's `dt` array where it has one (a restart: Phantom's init_ibin), else all on the
    /// bin of the shortest step any particle needs (a fresh start: Phantom's init_step), from
    /// which they relax. Then the opening half kicks.
    pub fn start_individual(
        &mut self,
        st: &mut State,
        prm: &Params,
        stops: Stops,
        limiter: bool,
        stats: Option<IndStats>,
    ) -> Result<()> {
        let n = st.parts.len();
        let mut ind = IndSteps::new(limiter);
        // the counts go on over restarts within a run
        if let Some(old) = stats {
            ind.stats = old;
        }
        ind.t0 = st.time;
        ind.len = stops.block_len(st.time);
        ind.fresh_tree = true;
        let p = &st.parts;
        let d = &st.derived;
        let from_dump = !st.fresh_start && d.dtstep.len() == n;
        let mut bins = vec![0u8; n];
        let mut kmax = 0u8;
        let mut res = Ok(());
        for (i, b) in bins.iter_mut().enumerate() {
            if !p.is_live_gas(i) {
                continue;
            }
            *b = if from_dump {
                let r = (ind.len / d.dtstep[i]).max(1.0).log2().round();
                (r as u8).min(MAX_BIN)
            } else {
                let (dtc, dtf, dtu) = super::particle_dt(p, d, prm, i);
                match bin_for(dtc.min(dtf).min(dtu), ind.len) {
                    Some(k) => k,
                    None => {
                        res = Err(too_short(st, None, i));
                        break;
                    }
                }
            };
            kmax = kmax.max(*b);
        }
        // (distributed: every rank's particles, own and halo, on the bins of the whole run)
        self.agreed(res)?;
        if self.distributed() {
            let mut k = [kmax];
            crate::ranks::world().max_u8(&mut k);
            kmax = k[0];
        }
        if !from_dump {
            bins.iter_mut().for_each(|b| *b = kmax);
        }
        ind.nbinmax = kmax;
        ind.escale = energy_scale(self.dist.as_ref(), st);
        ind.ibin = bins;
        ind.wake = (0..n).map(|_| AtomicU8::new(0)).collect();
        ind.twas = vec![st.time; n];
        ind.vhalf = st.parts.vel.clone();
        ind.uhalf = st.parts.u.clone();
        let t = st.time;
        for i in 0..n {
            if !st.parts.is_live_gas(i) {
                continue;
            }
            let hdt = 0.5 * bin_dt(ind.len, ind.ibin[i]);
            ind.twas[i] = t + hdt;
            ind.vhalf[i] += st.derived.acc[i] * hdt;
            if !ind.uhalf.is_empty() {
                ind.uhalf[i] += st.derived.dudt[i] * hdt;
            }
        }
        self.ind = Some(ind);
        Ok(())
    }

    /// One substep: to the next time at which some particle's step ends.
    pub fn step_individual(
        &mut self,
        st: &mut State,
        prm: &Params,
        ph: &Physics,
        stops: Stops,
    ) -> Result<Substep> {
        if ph.sink.create && st.gravity {
            // as the global step: creation first, from the derivatives there are; then only
            // the sinks' field anew (Phantom's individual build: the SPH forces of the
            // particles not active now keep the pushes of those accreted until their step ends)
            self.timers.start();
            let made = self.try_create(st, prm, ph);
            if made {
                self.sink_forces(st, prm, st.units.g_code());
                self.set_poten(st);
            }
            self.timers.stop(Pass::Sinks);
        }
        let ind = self.ind.as_mut().expect("individual timesteps started");
        if ind.tick == 0 && !std::mem::take(&mut ind.fresh_tree) {
            // every particle was updated at the end of the last substep: the tree is rebuilt and
            // the particles reordered along it; in between it is refitted
            self.rebuild(st);
        }
        let ind = self.ind.as_mut().expect("individual timesteps started");
        let kmax = ind.nbinmax;
        // to the next tick at which the shortest bin in use ends a step (the bins in use can
        // shrink at any tick, when the only particles of the shortest are accreted: the next
        // end is then that of the longer bin's schedule, not one such step on)
        let pmin = period(kmax);
        let next = (ind.tick / pmin + 1) * pmin;
        let (t_from, t_to) = (ind.time_at(ind.tick), ind.time_at(next));
        let ds = t_to - t_from;
        self.timers.start();
        // the drift, every live particle with its half-kicked velocity: with sinks here (their
        // pull in substeps of it), else — also before the first sink forms — in the
        // prediction pass below
        let with_sinks = ph.sinks && !st.sinks.is_empty();
        if with_sinks {
            std::mem::swap(&mut st.parts.vel, &mut ind.vhalf);
            self.timers.stop(Pass::Integrate);
            self.drift_with_sinks(st, prm, ph, ds);
            self.timers.start();
            let ind = self.ind.as_mut().expect("individual timesteps started");
            std::mem::swap(&mut st.parts.vel, &mut ind.vhalf);
        }
        let drift = (!with_sinks).then_some(ds);
        let ind = self.ind.as_mut().expect("individual timesteps started");
        ind.tick = next;
        st.time = ind.time_at(ind.tick);
        // one pass over every particle: (the drift,) the velocities (and u) the forces see,
        // predicted to now, and who is active (live gas whose step ends now)
        let t = st.time;
        let tick = ind.tick;
        let mut set = std::mem::take(&mut ind.spare);
        let n = st.parts.len();
        set.mask.resize(n, false);
        // (distributed: the own particles among the local ones, the rest the halo, which
        // goes through the same arithmetic as on its owners)
        let own = self.dist.as_ref().map_or(0..n, |d| d.own());
        let ind = self.ind.as_mut().expect("individual timesteps started");
        let alive: usize = {
            let p = &mut st.parts;
            let d = &st.derived;
            let (twas, vhalf, uhalf, ibin) = (&ind.twas, &ind.vhalf, &ind.uhalf, &ind.ibin);
            let (itype, h) = (&p.itype, &p.h);
            let ou = ph.energy.then(|| DisjointSlice::new(&mut p.u));
            let dom = &st.domain;
            let periodic = dom.any_periodic();
            // by chunks, each array sliced to the chunk (no bounds check per particle)
            p.vel
                .par_chunks_mut(CHUNK)
                .zip(p.pos.par_chunks_mut(CHUNK))
                .zip(set.mask.par_chunks_mut(CHUNK))
                .enumerate()
                .map(|(c, ((v, x), m))| {
                    let o = c * CHUNK;
                    let k = v.len();
                    let r = o..o + k;
                    let (x, m) = (&mut x[..k], &mut m[..k]);
                    let (it, hh, ib) = (&itype[r.clone()], &h[r.clone()], &ibin[r.clone()]);
                    let (vh, tw, acc) = (&vhalf[r.clone()], &twas[r.clone()], &d.acc[r]);
                    let mut alive = 0;
                    for j in 0..k {
                        let live = crate::particles::live_gas(it[j], hh[j]);
                        if live {
                            if let Some(ds) = drift {
                                // (as step::drift)
                                x[j] += vh[j] * ds;
                                if periodic {
                                    dom.wrap(&mut x[j]);
                                }
                            }
                            v[j] = vh[j] + acc[j] * (t - tw[j]);
                            if let Some(ou) = &ou {
                                let i = o + j;
                                // SAFETY: index i belongs to this iteration alone
                                unsafe { ou.set(i, uhalf[i] + d.dudt[i] * (t - tw[j])) };
                            }
                        }
                        m[j] = live && ends_at(tick, ib[j]);
                        alive += live as usize;
                    }
                    if o < own.start || o + k > own.end {
                        // (distributed: a chunk reaching into the halo, whose particles its
                        // owners count)
                        let (a, b) = (own.start.clamp(o, o + k) - o, own.end.clamp(o, o + k) - o);
                        alive = (a..b)
                            .filter(|&j| crate::particles::live_gas(it[j], hh[j]))
                            .count();
                    }
                    alive
                })
                .sum()
        };
        set.mark_nodes(&self.tree);
        let nact = set.list[own_span(&set.list, &own)].len();
        self.timers.stop(Pass::Integrate);
        self.agreed(guard::check_set(st, Stage::Integrate, Some(&set)))?;
        // (the own active particles: those this rank updates)
        let mine = own_span(&set.list, &own);
        // for the energy-error limit: |a|² of the active particles at the start of the steps
        // now ending
        // (kept in the integrator's storage, which then holds the longest next step allowed)
        let ma2_old: Option<Vec<f64>> = (ph.energy && prm.ind_tol_energy > 0.0).then(|| {
            let ind = self.ind.as_mut().expect("individual timesteps started");
            let mut old = std::mem::take(&mut ind.energy_cut);
            let a = &st.derived.acc;
            old.clear();
            old.par_extend(
                set.list[mine.clone()]
                    .par_iter()
                    .with_min_len(SMALL_JOB)
                    .map(|&i| a[i as usize].norm_squared()),
            );
            old
        });
        let acc_start: Option<Vec<V3>> = (ma2_old.is_some() && ph.gravity).then(|| {
            let ind = self.ind.as_mut().expect("individual timesteps started");
            let mut old = std::mem::take(&mut ind.acc_start);
            let a = &st.derived.acc;
            old.clear();
            old.par_extend(
                set.list[mine.clone()]
                    .par_iter()
                    .with_min_len(SMALL_JOB)
                    .map(|&i| a[i as usize]),
            );
            old
        });
        // h predicted (and ρ from it for those not updated), α relaxed, for every particle
        self.predict(st, prm, ph, ds, Some(&set.mask));
        self.active = Some(set);
        let res = self.derivs(st, prm, ph);
        let set = self.active.take().expect("set above");
        res?;
        self.timers.start();
        // (distributed: the local particles may have changed with the halo, chosen again in
        // the density pass; the own active ones are the same, in the same order)
        let own = self.dist.as_ref().map_or(0..st.parts.len(), |d| d.own());
        let upd = &set.list[own_span(&set.list, &own)];
        let ind = self.ind.as_mut().expect("individual timesteps started");
        // the energy-error limit (`ind_tol_energy`): KDK's energy error over a step is
        // ⅛ dt² Δ(Σ m|a|²) (the global step's measure, step::ENERGY_TOL_PER_STEP); here each
        // active particle's own part, ⅛ m dt² |Δ|a|²|, against its mass's share of the
        // tolerance × (E_kin + E_therm + |E_pot|). The next step is the one that would have
        // met the share, dt (share/err)^⅓ (the error going as dt³), above the last one or
        // below: a standard step-size controller, so that a particle held near its share
        // stays on its bin rather than climbing back to one whose error is eight times as
        // large (at the same setting, half the drift of a cut applied only above the share,
        // for 6% more updates).
        // Without it the blast's first steps and its front carry the individual integrator's
        // energy error (README "Individual timesteps")
        let budget = prm.ind_tol_energy * ind.escale;
        // and with self-gravity the kick: KDK's energy differs from the one it conserves by
        // ⅛ m |a|² dt² a particle, which shifts whenever its step does. Self-gravity pulls on
        // all the mass at once (in Evrard's ρ ∝ 1/r, GM(r)/r² is the same at every radius) and
        // a collapse shortens every step together, so those shifts add up: each particle's
        // ⅛ m |a|² dt² is held within its share too. (Without gravity |a| is large only at
        // fronts, where the limit above acts, and this bound would cost more updates than the
        // global step: README "Individual timesteps".)
        // And the other term of that difference (velocity Verlet's modified energy, e.g.
        // Hairer, Lubich & Wanner 2006 §IX.3): dt²/12 v·V''·v a unit mass, V''·v being the
        // rate −da/dt at which the particle's acceleration changes along its path, here
        // −Δa/dt over the step just ended — so ⅟₁₂ m dt |v·Δa| for that step, held within the
        // same share: in a collapse the infall runs down the steepening field, and this term,
        // not the kick, is what the shortening steps leave behind (Evrard: −2.7e-4 → −1.0e-4
        // at t = 0.8, README "Individual timesteps").
        let kick = if ph.gravity {
            (8.0 * budget).sqrt()
        } else {
            f64::INFINITY
        };
        let allowed: Option<Vec<f64>> = ma2_old.map(|mut c| {
            let (p, a, ibin, len) = (&st.parts, &st.derived.acc, &ind.ibin, ind.len);
            let a0 = acc_start.as_deref();
            upd.par_iter()
                .with_min_len(SMALL_JOB)
                .zip(c.par_iter_mut())
                .enumerate()
                .for_each(|(j, (&i, c))| {
                    let i = i as usize;
                    let dt = bin_dt(len, ibin[i]);
                    let err = 0.125 * p.mass(i) * dt * dt * (a[i].norm_squared() - *c).abs();
                    let budget = budget * p.mass(i);
                    let by_err = if err > 0.0 {
                        (budget / err).cbrt() * dt
                    } else {
                        f64::INFINITY
                    };
                    let mut by = by_err.min(kick / a[i].norm());
                    if let Some(a0) = a0 {
                        let va = p.vel[i].dot(&(a[i] - a0[j])).abs();
                        if va > 0.0 {
                            // ⅟₁₂ m dt'² |v·Δa|/dt ≤ the share
                            by = by.min((12.0 * (budget / p.mass(i)) * dt / va).sqrt());
                        }
                    }
                    *c = by;
                });
            c
        });
        let synced = ind.tick == TICKS;
        if synced {
            ind.t0 = st.time;
            ind.tick = 0;
            ind.len = stops.block_len(st.time);
        }
        let (len, tick) = (ind.len, ind.tick);
        // new bins, then the closing and opening half kicks of the active particles
        let limiter = ind.limiter;
        // with self-gravity and the energy-error limit, a move to a longer bin only where the
        // criteria allow one twice as long again (hysteresis): after a collapse every
        // particle's step lengthens at once, and each move up shifts KDK's energy offset by
        // 3/4 of its share; the particles that sit at a bin edge would otherwise hop up and
        // down and add those shifts (Evrard's bounce: +2.5e-4 → −1.3e-4 at t = 2, README)
        let hysteresis = u8::from(ph.gravity && allowed.is_some());
        let nbin = &self.fout.nbin;
        let (p, d) = (&st.parts, &st.derived);
        let mask = &set.mask;
        // each active particle's criteria, its new bin (Phantom's get_newbin and the limiter),
        // and the shortest step among them (with the lowest index on a tie, whatever the
        // thread count); a particle no bin can hold is reported by the lowest index
        type Shortest = (f64, usize, &'static str);
        let none: Shortest = (f64::INFINITY, usize::MAX, "none");
        let obin = DisjointSlice::new(&mut ind.ibin);
        let (shortest, unbinned) = upd
            .par_iter()
            .enumerate()
            .with_min_len(SMALL_JOB / 4)
            .map(|(j, &i)| {
                let i = i as usize;
                // SAFETY: the list holds each index once
                let b = unsafe { obin.get_mut(i) };
                let (dtc, dtf, dtu) = super::particle_dt(p, d, prm, i);
                let dte = allowed.as_ref().map_or(f64::INFINITY, |c| c[j]);
                let (dt, why) = if dtc <= dtf && dtc <= dtu && dtc <= dte {
                    (dtc, "Courant")
                } else if dtf <= dtu && dtf <= dte {
                    (dtf, "force")
                } else if dtu <= dte {
                    (dtu, "energy")
                } else {
                    (dte, "energy error")
                };
                let Some(want) = bin_for(dt, len) else {
                    return ((dt, i, why), Some(i));
                };
                let k = *b;
                let mut k = if want > k {
                    want
                } else if want + hysteresis < k && tick.is_multiple_of(period(k - 1)) {
                    k - 1
                } else {
                    k
                };
                if limiter {
                    k = k.max(nbin[i].saturating_sub(1));
                }
                *b = k;
                ((dt, i, why), None)
            })
            .reduce(
                || (none, None),
                |a: (Shortest, Option<usize>), b| {
                    let s = if b.0.0.total_cmp(&a.0.0).then(b.0.1.cmp(&a.0.1)).is_lt() {
                        b.0
                    } else {
                        a.0
                    };
                    let u = match (a.1, b.1) {
                        (Some(x), Some(y)) => Some(x.min(y)),
                        (x, y) => x.or(y),
                    };
                    (s, u)
                },
            );
        let floor = if shortest.1 != usize::MAX && shortest.0 < prm.dt_floor() {
            Err(Error::Run(guard::dt_floor_message(
                st,
                &ph.sink,
                shortest,
                prm.dt_floor(),
            )))
        } else {
            Ok(())
        };
        // (distributed: each rank's, the first rank's error to every rank)
        self.agreed(floor)?;
        self.agreed(unbinned.map_or(Ok(()), |i| Err(too_short(st, Some(&ph.sink), i))))?;
        let shortest = match &self.dist {
            Some(d) => d.least_dt(shortest),
            None => shortest,
        };
        let ind = self.ind.as_mut().expect("individual timesteps started");
        let (t0, kmaxb) = (ind.t0, ind.nbinmax);
        let energy = ph.energy;
        let IndSteps {
            ibin,
            twas,
            vhalf,
            uhalf,
            wake,
            flagged,
            escale,
            ..
        } = &mut *ind;
        // the closing and opening half kicks of the active particles, each with its own dt
        {
            let p = &mut st.parts;
            let d = &st.derived;
            let (ov, ou) = (DisjointSlice::new(&mut p.vel), DisjointSlice::new(&mut p.u));
            let (ovh, ouh) = (DisjointSlice::new(vhalf), DisjointSlice::new(uhalf));
            let otw = DisjointSlice::new(twas);
            let ibin = &*ibin;
            upd.par_iter().with_min_len(SMALL_JOB).for_each(|&i| {
                let i = i as usize;
                let hdt = 0.5 * bin_dt(len, ibin[i]);
                // SAFETY: the list holds each index once
                unsafe {
                    let tw = otw.get_mut(i);
                    let since = t - *tw + hdt;
                    let vh = ovh.get_mut(i);
                    *vh += d.acc[i] * since;
                    ov.set(i, *vh - d.acc[i] * hdt);
                    if energy {
                        let uh = ouh.get_mut(i);
                        *uh += d.dudt[i] * since;
                        ou.set(i, *uh - d.dudt[i] * hdt);
                    }
                    *tw = t + hdt;
                }
                wake[i].store(0, Ordering::Relaxed);
            });
        }
        if synced && energy {
            *escale = energy_scale(self.dist.as_ref(), st);
        }
        // the woken (a neighbour of an active particle more than a bin longer than it: its
        // step cut to end at the next synchronisation of the shorter bin, the kick up to the
        // cut with the force it had), visited from the force pass's list of those flagged;
        // every flag is cleared here
        let wake_on = limiter && !synced;
        let (p, d) = (&st.parts, &st.derived);
        let flagged = flagged.get_mut().unwrap_or_else(|e| e.into_inner());
        let dist = self.dist.as_ref();
        if let Some(dd) = dist {
            // (distributed: the flags this rank's force pass set on the halo to their owners,
            // every rank's on its own particles to it; each owner wakes its own)
            // SAFETY: AtomicU8 has the in-memory representation of u8, and no pass is running
            let flags = unsafe {
                std::slice::from_raw_parts_mut(wake.as_mut_ptr().cast::<u8>(), wake.len())
            };
            dd.gather_flags(flags);
            flagged.clear();
            flagged.extend((own.start as u32..own.end as u32).filter(|&i| flags[i as usize] > 0));
        }
        let mut woken = 0u64;
        let mut woken_list = Vec::new();
        for &i in flagged.iter() {
            let i = i as usize;
            let w = wake[i].swap(0, Ordering::Relaxed);
            if wake_on && !mask[i] && p.is_live_gas(i) && w > ibin[i] {
                let kw = w.min(kmaxb);
                let pw = period(kw);
                let start = (tick / pw) * pw;
                let twn = t0 + len * ((start as f64 + 0.5 * pw as f64) / TICKS as f64);
                let shift = twn - twas[i];
                vhalf[i] += d.acc[i] * shift;
                if energy {
                    uhalf[i] += d.dudt[i] * shift;
                }
                twas[i] = twn;
                ibin[i] = kw;
                woken += 1;
                if dist.is_some() {
                    woken_list.push(i as u32);
                }
            }
        }
        flagged.clear();
        if let Some(dd) = dist {
            // the halo's bins, times, half-step values and (for the sinks' creation at the next
            // substep's start, before the prediction) velocities and u from their owners: of
            // the particles kicked and woken now
            let p = &mut st.parts;
            let mut arrays = vec![
                as_bytes_mut(ibin.as_mut_slice()),
                as_bytes_mut(twas.as_mut_slice()),
                as_bytes_mut(vhalf.as_mut_slice()),
                as_bytes_mut(p.vel.as_mut_slice()),
            ];
            if energy {
                arrays.push(as_bytes_mut(uhalf.as_mut_slice()));
                arrays.push(as_bytes_mut(p.u.as_mut_slice()));
            }
            dd.refresh_some(&mut arrays, |k| {
                mask[k] || woken_list.binary_search(&(k as u32)).is_ok()
            });
        }
        let p = &st.parts;
        // the bins now in use (distributed: of every rank's own particles)
        let (kmin, kmax) = ibin[own.clone()]
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, b)| {
                let r = own.start + c * CHUNK..own.start + c * CHUNK + b.len();
                let (it, hh) = (&p.itype[r.clone()], &p.h[r]);
                let mut k = (MAX_BIN, 0u8);
                for j in 0..b.len() {
                    if crate::particles::live_gas(it[j], hh[j]) {
                        k = (k.0.min(b[j]), k.1.max(b[j]));
                    }
                }
                k
            })
            .reduce(|| (MAX_BIN, 0u8), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        let (nact, alive, woken, kmin, kmax) = match dist {
            Some(_) => {
                let mine = [nact as u64, alive as u64, woken, kmin.into(), kmax.into()];
                let all = crate::domains::comm::all_gather(crate::ranks::world(), &[mine]);
                all.iter().fold((0, 0, 0, MAX_BIN, 0), |a, r| {
                    (
                        a.0 + r[0] as usize,
                        a.1 + r[1] as usize,
                        a.2 + r[2],
                        a.3.min(r[3] as u8),
                        a.4.max(r[4] as u8),
                    )
                })
            }
            None => (nact, alive, woken, kmin, kmax),
        };
        ind.nbinmax = kmax;
        ind.stats.substeps += 1;
        ind.stats.updates += nact as u64;
        ind.stats.alive += alive as u64;
        ind.stats.woken += woken;
        ind.spare = set;
        if let Some(c) = allowed {
            ind.energy_cut = c;
        }
        if let Some(a0) = acc_start {
            ind.acc_start = a0;
        }
        self.timers.stop(Pass::Integrate);
        let ind = self.ind.as_ref().expect("individual timesteps started");
        self.agreed(guard::check_set(st, Stage::Integrate, Some(&ind.spare)))?;
        Ok(Substep {
            ds,
            active: nact,
            alive,
            bins: (kmin.min(kmax), kmax),
            why: shortest.2,
            synced,
        })
    }
}

/// The energy-error limit's scale per unit mass: (ekin + etherm + |epot|) / the gas mass
/// (distributed: of every rank's own particles, with the one-rank sums' bits; collective).
fn energy_scale(dist: Option<&super::distributed::Dist>, st: &State) -> f64 {
    use crate::energies::Over;
    let p = &st.parts;
    let mass = |i: usize| if p.is_live_gas(i) { p.mass(i) } else { 0.0 };
    let (e, m) = match dist {
        Some(d) => {
            let across = super::distributed::Across(d);
            let m = crate::parallel::total(&across.chunk_sums(|i| [mass(i)]));
            (crate::energies::totals_over(st, &across), m)
        }
        None => (
            crate::energies::totals(st),
            crate::parallel::det_sum(p.len(), mass),
        ),
    };
    (e.ekin + e.etherm + e.epot.abs()).max(1e-300) / m.max(1e-300)
}

/// Where the particles of `own` (a range of indices) are in `list` (ascending).
fn own_span(list: &[u32], own: &std::ops::Range<usize>) -> std::ops::Range<usize> {
    let at = |g: usize| list.partition_point(|&i| (i as usize) < g);
    at(own.start)..at(own.end)
}

/// The error when a particle needs a step shorter than bin [`MAX_BIN`] of the block.
fn too_short(st: &State, sink: Option<&crate::sinks::SinkParams>, i: usize) -> Error {
    Error::Run(format!(
        "individual timesteps: particle {} at t = {:e} needs a step shorter than dtmax/2^{MAX_BIN} (h = {:.3e}){}; \
         lower dtmax in the .in or run with ind_timesteps = F",
        st.parts.iorig.get(i).copied().unwrap_or(-1),
        st.time,
        st.parts.h.get(i).copied().unwrap_or(0.0),
        sink.and_then(|sp| guard::sink_gap(st, sp, i))
            .unwrap_or_default()
    ))
}
