//! The engine: its buffers, the derivatives (density, EOS, the switch's α_loc, forces, gravity,
//! the sinks' field), the predictor and the timestep criteria; the steps themselves are in
//! step/global.rs (no sinks) and step/substeps.rs (the sinks' pull in substeps), with the
//! corrector they share in step/corrector.rs. The global-timestep kick–drift–kick in Phantom's
//! form (physics.md "Time stepping"; Price et al. 2018 eqs. 70–73):
//!
//! v^{n+½} = v^n + ½dt a^n; r^{n+1} = r^n + dt v^{n+½}; v* = v^{n+½} + ½dt a^n;
//! a^{n+1} = a(r^{n+1}, v*); v^{n+1} = v^{n+½} + ½dt a^{n+1} (u likewise with du/dt).

use crate::error::Result;
use crate::gravity::fmm::{Only, gravity_add, gravity_of};
use crate::gravity::moments::{self, Moments};
use crate::hydro::density::{DensityIn, DensityOut, SwitchIn, density};
use crate::hydro::force::{ForceIn, ForceOpts, ForceOut, force};
use crate::hydro::switch::{alpha_loc_of, relaxed};
use crate::parallel::{CHUNK, DisjointSlice, SMALL_JOB, for_chunks};
use crate::params::Params;
use crate::particles::V3;
use crate::particles::{Particles, Sink};
use crate::physics::Physics;
use crate::sinks::create::{
    CreateIn, born, candidate_among, clump_sink, create, said_created, tested,
};
use crate::sinks::gravity::{GasSums, SinkField, sink_gravity, sink_timestep};

mod corrector;
pub mod distributed;
mod global;
pub mod guard;
pub mod individual;
mod shares;
mod substeps;
use crate::state::State;
use crate::timing::{Pass, Timers, timed};
use crate::tree::{ActiveSet, Tree};
use guard::Stage;
use rayon::prelude::*;

/// Reusable engine buffers: the tree and every per-pass output, kept across steps.
#[derive(Default)]
pub struct Engine {
    pub tree: Tree,
    dens: DensityOut,
    fout: ForceOut,
    vhalf: Vec<V3>,
    uhalf: Vec<f64>,
    sphi: Vec<f64>,
    sinkfield: SinkField,
    sink_vhalf: Vec<V3>,
    /// Substeps of the sinks' field taken so far in this run.
    pub substeps: u64,
    /// Particles accreted and sinks created so far in this run.
    pub accreted: usize,
    pub created: usize,
    pub timers: Timers,
    /// Leading-order energy error of the last step relative to the energy scale, and the dt it
    /// was made with (for the energy-error timestep control).
    pub last_energy_err: f64,
    pub last_dt: f64,
    /// The velocity error of the last step's first corrector (Phantom's measure, see
    /// [`Engine::timestep`]) and that step's dt, for the `tolv` criterion.
    pub tolv_err: f64,
    pub tolv_dt: f64,
    /// Corrector iterations on `tolv` beyond the first, so far in this run.
    pub tolv_iterations: u64,
    /// Steps whose velocity iterations stopped short of `tolv` (not contracting), and the time
    /// and error of the first.
    pub tolv_unconverged: (u64, (f64, f64)),
    /// The predicted velocities the last forces were computed with (the corrector's v*).
    vpred: Vec<V3>,
    /// The particles the passes update (individual timesteps; None: all).
    active: Option<ActiveSet>,
    /// With several ranks (src/ranks.rs): this rank's share of them for the density pass
    /// and for the forces (each split on its own measured time), and each rank's particle
    /// range for each, from the last [`Engine::derivs`].
    owned: [Option<ActiveSet>; 2],
    shares: [Vec<std::ops::Range<usize>>; 2],
    pub balance: shares::Balance,
    /// The individual-timestep integrator's state (None: the global timestep).
    pub ind: Option<individual::IndSteps>,
    /// Self-gravity of the active particles, computed beside the force pass (individual
    /// timesteps), added to their accelerations after it; the node moments it is computed
    /// from, built beside the density pass.
    gacc: Vec<V3>,
    gmom: Vec<Moments>,
    /// Hold the particles distributed across the ranks (step/distributed.rs), for a kernel
    /// of this support radius (in h), and this rank's part of them once they are.
    pub distribute: Option<f64>,
    pub dist: Option<distributed::Dist>,
    /// The state just loaded is this rank's share of the dump: these particles of the file.
    pub loaded: Option<std::ops::Range<u64>>,
    /// Halo choices redone in the run (distributed; every rank counts alike), kept across
    /// the states read anew after each dump.
    pub halo_rechosen: u64,
}

/// Largest leading-order energy error allowed per step, relative to the total energy (adiabatic
/// runs). KDK's energy error over one step is ⅛ dt² Δ(Σ m |a|²) to leading order (from
/// v^{n+1} − v^n = ½dt(a^n + a^{n+1}) and the semi-discrete conservation Σ m (v·a + du/dt) = 0);
/// it matters only while accelerations change fast, e.g. the first steps of a blast wave.
pub const ENERGY_TOL_PER_STEP: f64 = 1e-5;

/// Halo choices in one density pass before a distributed run gives up (each is made from the
/// h the last pass reached, so one or two suffice unless h runs away).
const MAX_HALO_CHOICES: usize = 8;

/// Σ m |a|² in a fixed order (distributed: over every rank's own particles, as one rank).
fn sum_ma2(eng: &Engine, st: &State) -> f64 {
    let p = &st.parts;
    let a = &st.derived.acc;
    let f = |i: usize| {
        if p.is_live_gas(i) {
            [p.mass(i) * a[i].norm_squared()]
        } else {
            [0.0]
        }
    };
    match eng.sums_across(f) {
        Some(parts) => crate::parallel::total(&parts),
        None => crate::parallel::det_sum(p.len(), |i| f(i)[0]),
    }
}

impl Engine {
    /// Gravity's grad-h term ζ per particle from the last density pass (empty without
    /// self-gravity).
    pub fn zeta(&self) -> &[f64] {
        &self.dens.zeta
    }

    /// Drop what the engine remembers of earlier steps (the energy-error control), as on a
    /// fresh start.
    pub fn forget_history(&mut self) {
        self.last_energy_err = 0.0;
        self.last_dt = 0.0;
        self.tolv_err = 0.0;
        self.tolv_dt = 0.0;
    }

    /// The derivatives a run starts from, as Phantom's get_derivs_initial: with the switch on,
    /// twice — the first with zero accelerations (nothing is known of them yet), the second
    /// with the first's, for ∇·a — and then α = max(α, α_loc). A full dump of our own carries
    /// the last force pass's accelerations (snapshot::ACC_TAGS): from one of those the first
    /// pass is not needed, and the run goes on with the ∇·a an uninterrupted Phantom run
    /// would take (every full dump is such a restart point: simulation::resume).
    pub fn initial_derivs(&mut self, st: &mut State, prm: &Params, ph: &Physics) -> Result<()> {
        let known = ph.switch && st.derived.acc.len() == st.parts.len();
        if !known {
            st.derived.acc.clear();
        }
        st.derived.ext_acc.clear();
        self.derivs(st, prm, ph)?;
        if ph.switch {
            if !known {
                self.derivs(st, prm, ph)?;
            }
            let d = &st.derived;
            for (a, &al) in st.parts.alpha.iter_mut().zip(&d.alphaloc) {
                *a = a.max(al);
            }
        }
        Ok(())
    }

    /// Before the derivatives of a step dt (Phantom's predict_sph): α of every live particle
    /// toward the α_loc of the last density pass, and h predicted from ∇·v
    /// (dh/dt = −(h/3ρ) dρ/dt = (h/3) ∇·v), the starting guess of the h–ρ iteration. With
    /// individual timesteps (`active`), the particles not on this substep also get ρ from their
    /// predicted h, ρ = m (h_fact/h)³, as they have no density solve.
    fn predict(
        &mut self,
        st: &mut State,
        prm: &Params,
        ph: &Physics,
        dt: f64,
        active: Option<&[bool]>,
    ) {
        self.timers.start();
        let p = &mut st.parts;
        let d = &mut st.derived;
        let n = p.len();
        let relax = ph.switch && d.alphaloc.len() == n && p.alpha.len() == n;
        let grow = d.divv.len() == n;
        // α (from the h it had), then h: two loops by chunks of plain slices, branch-free, so
        // that they vectorise (one loop with both cost 1.2 ms a substep on 10⁵ particles, one
        // thread)
        if relax {
            let (h, aloc, cs) = (&p.h, &d.alphaloc, &d.cs);
            let avdecay = prm.avdecayconst;
            for_chunks(&mut p.alpha, |r, al| {
                let (h, aloc, cs) = (&h[r.clone()], &aloc[r.clone()], &cs[r]);
                for j in 0..al.len() {
                    let r = relaxed(al[j], aloc[j], cs[j], h[j], dt, avdecay);
                    al[j] = if h[j] > 0.0 { r } else { al[j] };
                }
            });
        }
        if grow {
            use crate::particles::IGAS;
            let (itype, divv) = (&p.itype, &d.divv);
            // (ρ is written for gas alone, all of one mass)
            let (m, hfact) = (p.massoftype[IGAS as usize - 1], st.hfact);
            let grown = |h: f64, it: u8, dv: f64| {
                let ok = crate::particles::live_gas(it, h);
                (if ok { h * (1.0 + dt * dv / 3.0) } else { h }, ok)
            };
            match active {
                Some(a) if d.rho.len() == n => {
                    p.h.par_chunks_mut(CHUNK)
                        .zip(d.rho.par_chunks_mut(CHUNK))
                        .enumerate()
                        .for_each(|(c, (hs, rho))| {
                            let o = c * CHUNK;
                            let k = hs.len();
                            let (it, dv, a) = (&itype[o..o + k], &divv[o..o + k], &a[o..o + k]);
                            for j in 0..k {
                                let (h, ok) = grown(hs[j], it[j], dv[j]);
                                hs[j] = h;
                                if ok && !a[j] {
                                    rho[j] = m * (hfact / h).powi(3);
                                }
                            }
                        })
                }
                _ => for_chunks(&mut p.h, |r, hs| {
                    let (it, dv) = (&itype[r.clone()], &divv[r]);
                    for j in 0..hs.len() {
                        hs[j] = grown(hs[j], it[j], dv[j]).0;
                    }
                }),
            }
        }
        self.timers.stop(Pass::Integrate);
    }

    /// Rebuild the tree and reorder the particles (and every derived array) along it.
    pub fn rebuild(&mut self, st: &mut State) {
        self.timers.start();
        if let Some(radkern) = self.distribute {
            self.rebuild_distributed(st, radkern);
            self.timers.stop(Pass::Tree);
            return;
        }
        let (tree, order) = Tree::build(&st.parts.pos);
        st.parts.permute(&order);
        st.derived.permute(&order);
        if let Some(ind) = &mut self.ind {
            // what particles not updated on a substep keep, held here, follows them
            ind.permute(&order);
            let d = &mut self.dens;
            crate::state::permute_per_particle(&mut d.zeta, &order);
            crate::state::permute_per_particle(&mut d.gradv, &order);
            crate::state::permute_per_particle(&mut d.switch_src, &order);
            crate::state::permute_per_particle(&mut d.nneigh, &order);
            crate::state::permute_per_particle(&mut self.fout.dpot, &order);
        }
        self.tree = tree;
        self.timers.stop(Pass::Tree);
    }

    /// All derivatives at the current positions and velocities: h–ρ, EOS, the switch's α_loc,
    /// forces. α itself is not changed here (see [`Engine::predict`]).
    pub fn derivs(&mut self, st: &mut State, prm: &Params, ph: &Physics) -> Result<()> {
        self.timers.start();
        self.refit(st);
        // (distributed: how far the particles have moved since the halo was chosen; so far
        // that the halo cannot hold the pass, it is chosen again first)
        self.note_drift(st);
        if self.halo_drifted_out(st) {
            let h = st.parts.h.clone();
            self.rechoose_halo(st, &h);
            self.refit(st);
        }
        self.timers.stop(Pass::Tree);
        self.share_out(st);
        let mut tries = 0;
        while !self.density_pass(st, prm, ph)? {
            // (distributed: the halo did not hold every search; chosen again from the new h,
            // the pass redone from the same h)
            tries += 1;
            if tries > MAX_HALO_CHOICES {
                return Err(crate::error::Error::Run(format!(
                    "t = {:e}: the density pass's h kept growing past the halo chosen for it ({MAX_HALO_CHOICES} times)",
                    st.time
                )));
            }
            self.refit(st);
            self.share_out(st);
        }
        self.after_density(st, prm, ph)
    }

    /// The tree's boxes and h_max refitted to the particles (distributed: its stubs kept).
    fn refit(&mut self, st: &State) {
        if self.dist.is_some() {
            self.refit_distributed(&st.parts.pos, &st.parts.h);
        } else {
            self.tree.refit(&st.parts.pos, &st.parts.h);
        }
    }

    /// The density pass over the particles this rank updates, its h into the state. Returns
    /// false if, distributed, the halo did not hold every search (it has then been chosen
    /// again and the pass must be redone).
    fn density_pass(&mut self, st: &mut State, prm: &Params, ph: &Physics) -> Result<bool> {
        self.timers.start();
        if self.dist.is_some() {
            // (each own search's radius, for the halo's check)
            self.dens.searched.clear();
            self.dens.searched.resize(st.parts.len(), 0.0);
        }
        // the density pass rewrites every entry, so it writes into the state's own arrays
        // (lent to its output for the call) rather than into a second copy of them
        let d = &mut st.derived;
        let dens = &mut self.dens;
        dens.rho = std::mem::take(&mut d.rho);
        dens.omega = std::mem::take(&mut d.omega);
        dens.divv = std::mem::take(&mut d.divv);
        dens.curlv = std::mem::take(&mut d.curlv);
        let din = DensityIn {
            kernel: prm.kernel,
            hfact: st.hfact,
            tolh: prm.tolh,
            gravity: ph.gravity,
            gradv: prm.av_reconstruct,
            // ∇·a of the last force pass's accelerations (Phantom's fxyzu + fext)
            switch: ph.switch.then_some(SwitchIn {
                acc: &d.acc,
                ext: &d.ext_acc,
            }),
            active: self.owned[0].as_ref().or(self.active.as_ref()),
        };
        let with_moments = din.active.is_some() && ph.gravity;
        let res = match (din.active, ph.gravity) {
            (Some(_), true) => {
                // few particles active: the gravity's node moments (positions alone) are
                // built beside the density pass, which does not fill both cores alone
                let (p, tree) = (&st.parts, &self.tree);
                let gmom = &mut self.gmom;
                self.timers.start();
                let (((), tm), (res, td)) = rayon::join(
                    || timed(|| moments::build_into(tree, p, gmom)),
                    || timed(|| density(p, tree, &st.domain, &din, dens)),
                );
                self.timers
                    .stop_shared([(Pass::Density, td), (Pass::Gravity, tm)]);
                res
            }
            _ => density(&st.parts, &self.tree, &st.domain, &din, dens),
        };
        d.rho = std::mem::take(&mut dens.rho);
        d.omega = std::mem::take(&mut dens.omega);
        d.divv = std::mem::take(&mut dens.divv);
        d.curlv = std::mem::take(&mut dens.curlv);
        // (this rank's share of the pass is done: what follows waits for the others)
        self.balance.clock_out();
        crate::ranks::world().agree(res)?;
        let halo = match self.dist.is_some() {
            true => {
                let (h, searched) = (&self.dens.h, &self.dens.searched);
                self.halo_held(st, h, searched)
            }
            false => distributed::Halo::Held,
        };
        // (a global step's pass leaves what it made but h — ∇v, the switch's source — to be
        // read in this step alone, not carried to a new halo: its pass is redone instead)
        let halo = match halo {
            distributed::Halo::Narrow if self.ind.is_none() => distributed::Halo::Short,
            h => h,
        };
        if halo == distributed::Halo::Short {
            let h = std::mem::take(&mut self.dens.h);
            self.rechoose_halo(st, &h);
            self.timers.stop(Pass::Density);
            return Ok(false);
        }
        let dens = &self.dens;
        match self.owned[0].as_ref().or(self.active.as_ref()) {
            None => st.parts.h.copy_from_slice(&dens.h),
            Some(a) => {
                for &i in &a.list {
                    st.parts.h[i as usize] = dens.h[i as usize];
                }
            }
        }
        if halo == distributed::Halo::Narrow {
            // (every search was held: the results stand, in the state; the halo is chosen
            // again for the new h, importing them, and the passes' shares made anew)
            let h = std::mem::take(&mut self.dens.h);
            self.rechoose_halo(st, &h);
            self.refit(st);
            self.share_out(st);
            if with_moments {
                // (made beside the pass over the old local tree)
                self.timers.start();
                moments::build_into(&self.tree, &st.parts, &mut self.gmom);
                self.timers.stop(Pass::Gravity);
            }
        }
        self.share_density(st)?;
        self.timers.stop(Pass::Density);
        Ok(true)
    }

    /// All of [`Engine::derivs`] after the density pass: the EOS, the switch's α_loc, forces.
    fn after_density(&mut self, st: &mut State, prm: &Params, ph: &Physics) -> Result<()> {
        let n = st.parts.len();
        self.timers.start();
        let (d, dens) = (&mut st.derived, &self.dens);
        // equation of state: every particle, also those not updated now (from their predicted ρ
        // and u, as Phantom's cons2prim), so that the pressure an active particle feels from a
        // neighbour is its present one
        // (and the switch's α_loc from the new c_s in the same pass)
        let eos = &st.eos;
        let (u, h) = (&st.parts.u, &st.parts.h);
        let rho = &d.rho;
        d.pressure.resize(n, 0.0);
        d.cs.resize(n, 0.0);
        // (the density pass sizes switch_src to n whenever the switch is on)
        let src = &dens.switch_src;
        if ph.switch {
            d.alphaloc.resize(n, 0.0);
        } else {
            d.alphaloc.clear();
        }
        let (amin, amax) = (prm.alpha, prm.alphamax);
        // by chunks of plain slices, the EOS picked once a chunk: these loops vectorise (one
        // branchy loop over every particle cost 1.3 ms a substep on 10⁵ particles, one thread)
        let energy = ph.energy;
        d.pressure
            .par_chunks_mut(CHUNK)
            .zip(d.cs.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (pr, cs))| {
                let r = c * CHUNK..c * CHUNK + pr.len();
                let u = energy.then(|| &u[r.clone()]);
                eos.pressure_cs_into(&rho[r], u, pr, cs);
            });
        if ph.switch {
            let cs = &d.cs;
            for_chunks(&mut d.alphaloc, |r, al| {
                let (src, h, cs) = (&src[r.clone()], &h[r.clone()], &cs[r]);
                for j in 0..al.len() {
                    al[j] = alpha_loc_of(src[j], h[j], cs[j], amin, amax);
                }
            });
        }
        self.timers.stop(Pass::Density);
        self.agreed(guard::check_set(st, Stage::Density, self.active.as_ref()))?;
        self.agreed(guard::check_periodic_support(st, prm.kernel.radkern()))?;
        self.forces(st, prm, ph)
    }

    /// The forces at the current positions and velocities from the density pass's results
    /// (hydro, self-gravity, the sinks' field): all of [`Engine::derivs`] after the EOS, and
    /// what the corrector's iterations on `tolv` redo with new velocities (Phantom's derivs
    /// with icall = 2).
    fn forces(&mut self, st: &mut State, prm: &Params, ph: &Physics) -> Result<()> {
        let d = &mut st.derived;
        self.timers.start();
        match self.owned[1].as_ref().or(self.active.as_ref()) {
            // (only the active particles' h has changed since derivs refitted the tree)
            Some(set) => self.tree.refit_h(&st.parts.h, set),
            None => self.tree.refit(&st.parts.pos, &st.parts.h),
        }
        self.timers.stop(Pass::Tree);
        let theta = prm.tree_accuracy;
        // (distributed: the other ranks' nodes and particles the gravity walk needs, first)
        let essential = if ph.gravity && self.dist.is_some() {
            self.timers.start();
            let e = self.essential_gravity(&st.parts, theta);
            self.timers.stop(Pass::Gravity);
            e
        } else {
            None
        };
        let fin = ForceIn {
            rho: &d.rho,
            omega: &d.omega,
            pressure: &d.pressure,
            cs: &d.cs,
            zeta: &self.dens.zeta,
            gradv: &self.dens.gradv,
            active: self.owned[1].as_ref().or(self.active.as_ref()),
            bins: self.ind.as_ref().and_then(|ind| ind.bins()),
        };
        let g = st.units.g_code();
        let opts = ForceOpts {
            beta: prm.beta,
            energy: ph.energy,
            alphau: if ph.conductivity { prm.alphau } else { 0.0 },
            cond_vsig_velocity: ph.gravity,
            kernel: prm.kernel,
            gravity_g: ph.gravity.then_some(g),
            reconstruct: prm.av_reconstruct.then_some(1.0 / st.hfact),
        };
        // as the density pass, the force pass writes into the state's arrays lent to it
        let fout = &mut self.fout;
        fout.acc = std::mem::take(&mut d.acc);
        fout.dudt = std::mem::take(&mut d.dudt);
        fout.vsigmax = std::mem::take(&mut d.vsigmax);
        match (fin.active, ph.gravity) {
            (Some(set), true) => {
                // few particles active: neither pass fills both cores alone (few targets,
                // few leaves), so they run side by side, the
                // gravity into its own array; the sums are those of the sequential order
                // (hydro, then + gravity), so the results are the same
                let n_whole = self.dist.as_ref().map_or(0, |d| d.n_total());
                let own = self.dist.as_ref().map(|d| d.own());
                let (p, tree, dom) = (&st.parts, &self.tree, &st.domain);
                let (gacc, phi, gmom) = (&mut self.gacc, &mut d.phi, &self.gmom);
                if self.active.is_none() {
                    // a rank's share of a global step: Φ anew for all, as the walk over every
                    // particle makes it (0 where accreted; the other ranks' shares follow)
                    phi.clear();
                }
                gacc.resize(p.len(), V3::zeros());
                phi.resize(p.len(), 0.0);
                self.timers.start();
                // (the gravity on this thread at once: its walk's first targets are one at a
                // time)
                let only = Only {
                    active: set,
                    mom: gmom,
                };
                let (((), tg), ((), tf)) = rayon::join(
                    || {
                        timed(|| match (&essential, own) {
                            (Some(e), Some(own)) => e.field(theta, g, n_whole, gacc, phi, own),
                            _ => gravity_of(p, tree, theta, g, gacc, phi, only, None),
                        })
                    },
                    || timed(|| force(p, tree, dom, &fin, opts, fout)),
                );
                self.timers
                    .stop_shared([(Pass::Force, tf), (Pass::Gravity, tg)]);
                let acc = DisjointSlice::new(&mut fout.acc);
                set.list.par_iter().with_min_len(SMALL_JOB).for_each(|&i| {
                    let i = i as usize;
                    if p.is_live_gas(i) {
                        // SAFETY: the list holds each index once
                        unsafe { acc.set(i, *acc.get(i) + gacc[i]) };
                    }
                });
            }
            _ => {
                self.timers.start();
                force(&st.parts, &self.tree, &st.domain, &fin, opts, fout);
                self.timers.stop(Pass::Force);
                if ph.gravity {
                    self.timers.start();
                    gravity_add(&st.parts, &self.tree, theta, g, &mut fout.acc, &mut d.phi);
                    self.timers.stop(Pass::Gravity);
                }
            }
        }
        d.acc = std::mem::take(&mut fout.acc);
        d.dudt = std::mem::take(&mut fout.dudt);
        d.vsigmax = std::mem::take(&mut fout.vsigmax);
        if ph.gravity {
            self.timers.start();
            // the kernel-softening part of the potential, from the neighbour loop
            let p = &st.parts;
            if self.fout.dpot.len() == p.len() {
                match self.owned[1].as_ref().or(self.active.as_ref()) {
                    None => {
                        for (phi, dp) in d.phi.iter_mut().zip(&self.fout.dpot) {
                            *phi += dp;
                        }
                    }
                    Some(set) => {
                        for &i in &set.list {
                            d.phi[i as usize] += self.fout.dpot[i as usize];
                        }
                    }
                }
            }
            self.timers.stop(Pass::Gravity);
        }
        self.share_forces(st, ph)?;
        if ph.sinks {
            self.timers.start();
            self.sink_forces(st, prm, g);
            self.timers.stop(Pass::Sinks);
        }
        self.set_poten(st);
        self.agreed(guard::check_set(st, Stage::Force, self.active.as_ref()))
    }

    /// Sink–gas and sink–sink gravity: the gas's acceleration by the sinks to
    /// `derived.ext_acc`, their potential per unit mass to `sphi`; the sinks' own accelerations
    /// go to `derived.sink_acc`.
    fn sink_forces(&mut self, st: &mut State, prm: &Params, g: f64) {
        let d = &mut st.derived;
        let across = self.dist.as_ref().map(distributed::Across);
        sink_field(
            &st.parts,
            &st.sinks,
            g,
            prm.h_soft_sinksink,
            d,
            (&mut self.sphi, &mut self.sinkfield),
            across.as_ref().map(|a| a as &dyn GasSums),
        );
        d.sink_acc.clone_from(&self.sinkfield.acc);
        d.sink_fss.clone_from(&self.sinkfield.fss);
        d.epot_ss = self.sinkfield.epot_ss;
    }

    /// `poten` = ½ m Φ_self + m Φ_sinks, so that Σ poten is the gravitational energy (as
    /// Phantom's dumps), made anew from the two parts each time. (`derived.phi` holds the
    /// self-gravity alone: with individual timesteps a particle not active keeps the Φ_self of
    /// its last update, while the sinks' part is at the current positions for all.)
    fn set_poten(&self, st: &mut State) {
        let (p, d) = (&st.parts, &mut st.derived);
        let n = p.len();
        let (self_grav, sinks) = (d.phi.len() == n, self.sphi.len() == n);
        if !self_grav && !sinks {
            return;
        }
        if let Some(set) = &self.active
            && !sinks
            && d.poten.len() == n
        {
            // only the active particles' Φ_self has changed
            for &i in &set.list {
                let i = i as usize;
                d.poten[i] = 0.5 * p.mass(i) * d.phi[i];
            }
            return;
        }
        d.poten.clear();
        d.poten.extend((0..n).map(|i| {
            let mut e = 0.0;
            if self_grav {
                e = 0.5 * p.mass(i) * d.phi[i];
            }
            if sinks {
                e += p.mass(i) * self.sphi[i];
            }
            e
        }));
    }

    /// The next timestep (Price et al. 2018 §2.3.2; Phantom's evolve): the minimum over moving
    /// particles of the Courant condition C_cour h / v_sig,max, the force condition
    /// C_force √(h/|a|) on the SPH forces alone (the sinks' pull is integrated in substeps,
    /// see [`Engine::step`]) and, adiabatic, du/dt's C_cour u / |du/dt|; then the step limits
    /// from the last step's errors: the energy error's and the velocity iterations'
    /// (`tolv`, Phantom's dterr). With no moving gas left, the sinks' own criterion. Returns
    /// (dt, particle index, which criterion).
    pub fn timestep(&self, st: &State, prm: &Params) -> (f64, usize, &'static str) {
        let p = &st.parts;
        let d = &st.derived;
        let min = |a: (f64, usize, &'static str), b: (f64, usize, &'static str)| {
            if b.0.total_cmp(&a.0).then(b.1.cmp(&a.1)).is_lt() {
                b
            } else {
                a
            }
        };
        let none = (f64::INFINITY, usize::MAX, "none");
        // (the smallest of all criteria, the smallest of Courant and force alone)
        // (distributed: over the own particles, then the least of every rank's)
        let range = self.dist.as_ref().map_or(0..p.len(), |d| d.own());
        let (best, dtcf) = range
            .into_par_iter()
            .filter(|&i| p.is_live_gas(i))
            .map(|i| {
                let (dtc, dtf, dtu) = particle_dt(p, d, prm, i);
                let cf = min((dtc, i, "Courant"), (dtf, i, "force"));
                (min(cf, (dtu, i, "energy")), cf)
            })
            .reduce(|| (none, none), |a, b| (min(a.0, b.0), min(a.1, b.1)));
        let (best, dtcf) = match &self.dist {
            Some(d) => (d.least_dt(best), d.least_dt(dtcf)),
            None => (best, dtcf),
        };
        if best.2 == "none" {
            // no moving gas left to set it: the sinks' own criterion
            return if st.sinks.is_empty() {
                (f64::INFINITY, 0, "none")
            } else {
                (self.ext_timestep(st, prm), 0, "sink")
            };
        }
        let mut best = best;
        // energy-error control: the error per step scales as dt³
        if self.last_energy_err > ENERGY_TOL_PER_STEP && self.last_dt > 0.0 {
            let dte = self.last_dt * (ENERGY_TOL_PER_STEP / self.last_energy_err).cbrt();
            best = min(best, (dte, best.1, "energy error"));
        }
        // Phantom's dterr (step_leapfrog's check_velocity_error): the velocity error of the
        // last corrector, err = max|v − v*|² / √⟨v²⟩, against tolv, scaled by (dt/dt_cf)² when
        // Courant and force would allow more than the step taken; the error goes as dt²
        if self.tolv_err > f64::EPSILON && self.tolv_dt > 0.0 {
            let mut errtol = prm.tolv;
            if dtcf.0 > self.tolv_dt && dtcf.0.is_finite() {
                errtol *= (self.tolv_dt / dtcf.0).powi(2);
            }
            let dterr = self.tolv_dt * (errtol / self.tolv_err).sqrt();
            best = min(best, (dterr, best.1, "tolv"));
        }
        best
    }

    /// The substep for the sinks' pull: C_force / √(max G M / r³) over gas and sink pairs
    /// (Phantom's dtextforce).
    fn ext_timestep(&self, st: &State, prm: &Params) -> f64 {
        // (the max of G M/r³ over the gas; distributed, over every rank's)
        let mut fmax = [self.sinkfield.fonr.iter().cloned().fold(0.0, f64::max)];
        if let Some(d) = &self.dist {
            crate::energies::Over::max(&distributed::Across(d), &mut fmax);
        }
        sink_timestep(
            &st.sinks,
            fmax[0],
            st.units.g_code(),
            prm.h_soft_sinksink,
            prm.c_force,
        )
    }
}

impl Engine {
    /// One attempt at sink creation with the current derivatives; true if a sink formed.
    fn try_create(&mut self, st: &mut State, prm: &Params, ph: &Physics) -> bool {
        let d = &st.derived;
        // (no candidate, the usual case, costs one parallel scan in create(): no allocation)
        // u is read while create() marks particles accreted: lend it out meanwhile (no copy)
        let u = std::mem::take(&mut st.parts.u);
        let cin = CreateIn {
            rho: &d.rho,
            divv: &d.divv,
            phi: &d.phi,
            phi_sinks: &self.sphi,
            pressure: &d.pressure,
            u: ph.energy.then_some(&u[..]),
            eos: &st.eos,
        };
        let made = if self.dist.is_some() {
            let held = (&mut st.parts, &mut st.sinks, &st.domain);
            self.create_across(held, (st.time, st.units.g_code()), &cin, prm, ph)
        } else {
            create(
                &mut st.parts,
                &cin,
                &mut st.sinks,
                &self.tree,
                &st.domain,
                st.units.g_code(),
                &ph.sink,
                st.time,
                prm.kernel.radkern(),
            )
        };
        st.parts.u = u;
        if made.is_some() {
            self.created += 1;
        }
        made.is_some()
    }
}

impl Engine {
    /// Sink creation when distributed (collective): the densest candidate of every rank's
    /// own, ties to the first in the global order, as one rank picks it; its rank tests it
    /// (its clump lies within the halo: the kernel's support) and sends the outcome — the
    /// new sink and its clump — to every rank, which adds the sink and marks the clump's
    /// particles it holds accreted.
    fn create_across(
        &self,
        (parts, sinks, dom): (&mut Particles, &mut Vec<Sink>, &crate::boundary::Domain),
        (time, g): (f64, f64),
        cin: &CreateIn<'_>,
        prm: &Params,
        ph: &Physics,
    ) -> Option<usize> {
        let d = self.dist.as_ref()?;
        let c = crate::ranks::world();
        let sp = &ph.sink;
        let p = &*parts;
        let mine = candidate_among(p, cin, sinks, sp, d.own());
        let rec = mine.map_or([0, u64::MAX, u64::MAX], |i| {
            [cin.rho[i].to_bits(), d.global(i), c.rank() as u64]
        });
        let all = crate::domains::comm::all_gather(c, &[rec]);
        // (the densest; the first in the global order on a tie)
        let best = all.iter().filter(|r| r[1] != u64::MAX).min_by(|a, b| {
            f64::from_bits(b[0])
                .total_cmp(&f64::from_bits(a[0]))
                .then(a[1].cmp(&b[1]))
        })?;
        // the owner's outcome: [mass, pos, vel, spin] and the clump's global indices
        let mut out: Vec<f64> = Vec::new();
        if best[2] as usize == c.rank() {
            let i = mine.expect("this rank's candidate");
            let held = (&self.tree, dom);
            if let Some(clump) = tested(p, i, cin, held, g, sp, time, prm.kernel.radkern()) {
                let s = clump_sink(p, &clump, sp, time);
                if sp.debug {
                    said_created(sinks.len() + 1, time, p.iorig[i], clump.len(), s.mass);
                }
                out.push(s.mass);
                for v in [s.pos, s.vel, s.spin] {
                    out.extend([v[0], v[1], v[2]]);
                }
                out.extend(clump.iter().map(|&j| d.global(j as usize) as f64));
            }
        }
        let got = crate::domains::comm::all_gather(c, &out);
        if got.is_empty() {
            return None;
        }
        let v3 = |k: usize| V3::new(got[k], got[k + 1], got[k + 2]);
        let s = born(sp, time, got[0], [v3(1), v3(4), v3(7)]);
        for &j in &got[10..] {
            if let Some(k) = d.local_of(j as u64) {
                parts.h[k] = -parts.h[k].abs();
            }
        }
        sinks.push(s);
        Some(sinks.len() - 1)
    }
}

/// Drift every live gas particle with its velocity in `st.parts.vel` over ds (positions wrapped
/// into a periodic box); fixed boundary and accreted particles stay.
fn drift(st: &mut State, ds: f64) {
    let dom = &st.domain;
    let p = &mut st.parts;
    let (itype, h) = (&p.itype, &p.h);
    p.pos
        .par_iter_mut()
        .zip(p.vel.par_iter())
        .enumerate()
        .for_each(|(i, (x, v))| {
            if itype[i] == crate::particles::IGAS && h[i] > 0.0 {
                *x += *v * ds;
                dom.wrap(x);
            }
        });
}

/// One particle's own timestep criteria (Price et al. 2018 §2.3.2): Courant
/// C_cour h / v_sig,max, force C_force √(h/|a|) on the SPH forces and, adiabatic, u may not fall
/// by more than a fraction C_cour per step, C_cour u / |du/dt| (keeps u > 0 and the steep start
/// of a blast accurate). Returns (Courant, force, energy).
#[inline]
pub(crate) fn particle_dt(
    p: &crate::particles::Particles,
    d: &crate::state::Derived,
    prm: &Params,
    i: usize,
) -> (f64, f64, f64) {
    let h = p.h[i];
    let vs = d.vsigmax[i];
    let dtc = if vs > 0.0 {
        prm.c_cour * h / vs
    } else {
        f64::INFINITY
    };
    let a = d.acc[i].norm();
    let dtf = if a > 0.0 {
        prm.c_force * (h / a).sqrt()
    } else {
        f64::INFINITY
    };
    let dtu = if !d.dudt.is_empty() && d.dudt[i] < 0.0 {
        prm.c_cour * p.u[i] / -d.dudt[i]
    } else {
        f64::INFINITY
    };
    (dtc, dtf, dtu)
}

/// The sinks' field at the current positions: the gas's acceleration by the sinks into
/// `d.ext_acc` (overwritten), their potential per unit mass into `sphi` (overwritten; both stay empty while there is no sink), and the sinks'
/// own accelerations and criteria into `field`.
fn sink_field(
    p: &crate::particles::Particles,
    sinks: &[crate::particles::Sink],
    g: f64,
    h_soft_sinksink: f64,
    d: &mut crate::state::Derived,
    (sphi, field): (&mut Vec<f64>, &mut SinkField),
    across: Option<&dyn GasSums>,
) {
    d.ext_acc.clear();
    sphi.clear();
    if !sinks.is_empty() {
        // none of these arrays exist until there is a sink
        d.ext_acc.resize(p.len(), V3::zeros());
        sphi.resize(p.len(), 0.0);
    }
    sink_gravity(
        p,
        sinks,
        g,
        h_soft_sinksink,
        &mut d.ext_acc,
        sphi,
        field,
        across,
    );
}
