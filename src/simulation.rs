//! `sph run`: read the `.in` and the dump it names, then step to `tmax`, writing dumps every
//! `dtmax`, the `.ev` file and the rewritten `.in` (Phantom's restart convention).

use crate::energies;
use crate::error::{Error, Result};
use crate::io::atomic;
use crate::io::ev::EvWriter;
use crate::io::naming::{bump_logfile, dump_name, parse_dump_name, prefix_of};
use crate::io::snapshot::{self, HeaderParams};
use crate::params::{InLayout, Params, timestamp};
use crate::physics::Physics;
use crate::state::State;
use crate::step::Engine;
use crate::step::individual::Stops;
use crate::timing::Pass;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How a run went, for the caller and tests.
#[derive(Clone, Debug)]
pub struct RunSummary {
    pub steps: u64,
    pub wall: f64,
    pub npart: usize,
    pub dumps: Vec<PathBuf>,
    pub final_time: f64,
    /// The wall time per pass, as the table printed at the end of a run.
    pub timing: String,
    /// Corrector iterations on `tolv` beyond the first, over the run, and the steps where
    /// they stopped above it.
    pub tolv_iterations: u64,
    pub tolv_unconverged: u64,
    /// With individual timesteps: substeps, particle updates and the live particles summed
    /// over substeps (updates / alive = the mean active fraction).
    pub ind: Option<crate::step::individual::IndStats>,
}

#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// No progress lines (tests).
    pub quiet: bool,
}

/// The state and the physics of a run from a dump and the `.in`: the one way a run starts,
/// whether from the setup's dump, on a restart, or on going on past a full dump of its own
/// (which is what makes a continuation bit-identical to the uninterrupted run).
/// With `share`, only those particles of the dump are read (a rank's share, distributed).
fn load(
    dump_path: &Path,
    prm: &Params,
    share: Option<std::ops::Range<usize>>,
) -> Result<(State, Physics)> {
    let mut st = match share {
        Some(r) => snapshot::read_state_part(dump_path, r)?,
        None => snapshot::read_state(dump_path)?,
    };
    let header_gamma = st.eos.gamma();
    st.eos = crate::eos::eos_from_params(&st, prm, header_gamma)?;
    st.hfact = prm.hfact;
    if let Some(g) = prm.selfgravity {
        st.gravity = g;
    }
    if !prm.switch_on() || st.fresh_start {
        // constant α, or a fresh start: every particle starts at α_min and the switch raises it
        st.parts.alpha.iter_mut().for_each(|a| *a = prm.alpha);
    }
    let ph = Physics::decide(&st, prm)
        .map_err(|m| Error::Input(format!("{}: {m}", dump_path.display())))?;
    Ok((st, ph))
}

/// [`load`], then the first derivatives (and, on a fresh start, the initial totals that the
/// conservation figures are measured from), with no memory of earlier steps in `eng`.
pub fn start(dump_path: &Path, prm: &Params, eng: &mut Engine) -> Result<(State, Physics)> {
    let distributed = distribute(prm)?;
    let share = share_to_read(dump_path, distributed);
    let (mut st, ph) = load(dump_path, prm, share.clone())?;
    eng.forget_history();
    // (the individual integrator starts anew below, its counts going on: its arrays are
    // another state's, which the passes of the first derivatives must not read)
    let ind_stats = eng.ind.take().map(|i| i.stats);
    // (a state read anew: distributed anew)
    eng.dist = None;
    eng.distribute = distributed.then(|| prm.kernel.radkern());
    eng.loaded = None;
    if let Some(r) = share {
        if eng.distribute.is_some() {
            eng.loaded = Some(r.start as u64..(r.start + st.parts.len()) as u64);
        } else {
            // (the header promised what the state did not keep: read it whole)
            (st, _) = load(dump_path, prm, None)?;
        }
    }
    eng.rebuild(&mut st);
    eng.initial_derivs(&mut st, prm, &ph)?;
    if prm.ind_timesteps {
        // (a run starts at a dump time: the next dump is one interval on)
        let blocks = stops(prm, st.time);
        eng.start_individual(&mut st, prm, blocks, prm.ind_limiter, ind_stats)?;
    }
    if st.fresh_start {
        let t = eng.totals(&st);
        st.conserv_in = [t.mass, t.etot, t.angtot(), t.totmom()];
    }
    Ok((st, ph))
}

/// Whether a run holds its particles distributed across the ranks (step/distributed.rs), with
/// several ranks: by default on the global timestep; on individual timesteps when asked
/// (`SPH_DISTRIBUTED=1`: the decomposition is static between the tree's rebuilds, and a
/// substep's active particles — a collapsing core — may all lie in one rank's domain, which
/// then works while the others wait: README "Distributed memory"). `SPH_DISTRIBUTED=0` asks
/// for the replicated stage (every rank holds every particle, each substep's active
/// particles split evenly). Another value of the variable is refused.
fn distribute(prm: &Params) -> Result<bool> {
    let asked = match std::env::var("SPH_DISTRIBUTED") {
        Err(_) => !prm.ind_timesteps,
        Ok(v) if v == "1" => true,
        Ok(v) if v == "0" => false,
        Ok(v) => {
            return Err(Error::Input(format!(
                "SPH_DISTRIBUTED = '{v}': expected 0 (every rank holds every particle) or 1 \
                 (each rank its own particles: the default with several ranks on the global timestep)"
            )));
        }
    };
    Ok(asked && crate::ranks::world().size() > 1)
}

/// The particles of the dump this rank reads, where the run will hold them distributed (an
/// even run of the file's order, from the header's count): None to read it whole.
fn share_to_read(dump_path: &Path, distributed: bool) -> Option<std::ops::Range<usize>> {
    if !distributed {
        return None;
    }
    let d = crate::io::fits::header(dump_path)?;
    let n = usize::try_from(d.int("nparttot")?).ok()?;
    let c = crate::ranks::world();
    let (me, r) = (c.rank(), c.size());
    Some(n * me / r..n * (me + 1) / r)
}

/// A run that failed mid-way: its state goes to `<prefix>_crash` (a full dump, for Splash or
/// `sph info`), and the message says so and names the last good dump. Distributed, the crash
/// dump is written from every rank's part (collective), and so only where every rank is known
/// to have met the error at the same point; otherwise none is written.
fn crash(
    st: &State,
    eng: &Engine,
    hp: &HeaderParams,
    out: &Outputs,
    last_good: Option<&PathBuf>,
    err: Error,
) -> Error {
    let Error::Run(msg) = err else {
        return err;
    };
    let good = last_good.map_or("none this run".to_string(), |p| p.display().to_string());
    let ranks = crate::ranks::world();
    if eng.distributed() && !ranks.all_failed() {
        // (each rank holds only its part of the state, and the error may be one rank's)
        return Error::Run(format!(
            "{msg}; no crash dump (the state is distributed across the ranks); last good dump: {good}"
        ));
    }
    if !eng.distributed() && !ranks.is_root() {
        // (rank 0 writes it: every rank has the same state and the same error)
        return Error::Run(msg);
    }
    let path = out.dir.join(format!("{}_crash", out.prefix));
    let wrote = match write_state(st, eng, hp, true, &path) {
        Ok(()) => format!("state written to {}", path.display()),
        Err(e) => format!("crash dump not written ({e})"),
    };
    Error::Run(format!("{msg}; {wrote}; last good dump: {good}"))
}

/// The dump of the run's state to `path`: from every rank's own particles where they are
/// distributed (collective; rank 0 gathers them a window at a time and writes), else by rank
/// 0 from the whole state it holds.
fn write_state(st: &State, eng: &Engine, hp: &HeaderParams, full: bool, path: &Path) -> Result<()> {
    let make = |st: &State, types, r| {
        let id = snapshot::fileid(full, st.gravity, &timestamp());
        snapshot::to_dump_of(st, hp, full, &id, types, r)
    };
    if eng.distributed() {
        eng.write_dump_across(st, path, make)
    } else if crate::ranks::world().is_root() {
        let all = 0..st.parts.len();
        let d = make(st, snapshot::types_of(st, all.clone()), all);
        atomic::write_with(path, |f| d.write_to(f))
    } else {
        Ok(())
    }
}

struct Outputs {
    dir: PathBuf,
    prefix: String,
    next_dump: i64,
    in_path: PathBuf,
    logfile_bumped: bool,
    /// The run started from the setup's `.tmp` dump.
    fresh: bool,
}

/// `sph run`: open the run, write its first dump, step to tmax (each step: choose dt and
/// advance, record the `.ev` line, dumps and the wall-time limits, the progress line), report.
pub fn run(in_path: &Path, opts: &RunOptions) -> Result<RunSummary> {
    let mut r = Run::open(in_path, opts)?;
    if r.first_dump()? {
        return Ok(r.summary);
    }
    while r.st.time < r.prm.tmax - r.eps() {
        let (dt, why) = r.advance()?;
        let (at_dump, finished) = r.record(dt)?;
        let stop = r.dumps(at_dump, finished)?;
        r.progress_line(dt, why, at_dump || finished);
        if finished {
            break;
        }
        if stop {
            r.say_stopped();
            break;
        }
    }
    Ok(r.finish())
}

/// The wall clocks a run keeps: for the progress line, its estimate to finish, and the
/// wall-time limits.
struct Clock {
    wall0: Instant,
    steps0: Instant,
    last_print: Instant,
    /// (wall clock, simulated time) at the progress lines of the last half minute.
    paces: std::collections::VecDeque<(Instant, f64)>,
    /// The last dump's wall clock, the wall time between the last two dumps (0 until there
    /// are two), and the full dumps written this run.
    last_dump: Instant,
    per_dump: f64,
    full_dumps: i64,
}

/// A run in progress: what the stages of [`run`] carry from step to step.
struct Run {
    quiet: bool,
    prm: Params,
    st: State,
    ph: Physics,
    hp: HeaderParams,
    eng: Engine,
    out: Outputs,
    /// The `.ev` (rank 0 alone writes files).
    ev: Option<EvWriter>,
    root: bool,
    sink_out: crate::io::sinkfile::SinkOutput,
    summary: RunSummary,
    clock: Clock,
    /// The time of the next dump, and where the run started.
    tnext: f64,
    t_start: f64,
    nsteps: u64,
    /// Particle updates since the last `.ev` line: Phantom writes the `.ev` once 1.99 N updates
    /// have been made since the last (every second step with the global timestep) and at dumps.
    /// (The sinks' line is written every step and substep: one line per sink is cheap, and the
    /// accretion rates are measured from it; Phantom's individual build thins it to one per
    /// 0.99 N updates.)
    updates_since_ev: u64,
    /// The last substep (individual timesteps), for the progress line.
    last_substep: Option<crate::step::individual::Substep>,
    /// How often each criterion set the step (reported at the end).
    limits: std::collections::BTreeMap<&'static str, u64>,
    watch: crate::watch::Watch,
}

impl Run {
    /// Read the `.in` and the dump it names, start the engine, open the `.ev` and sink files.
    fn open(in_path: &Path, opts: &RunOptions) -> Result<Run> {
        let wall0 = Instant::now();
        let prm = Params::read(in_path)?;
        let dir = in_path.parent().map(Path::to_path_buf).unwrap_or_default();
        let dir = if dir.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            dir
        };
        let dump_path = dir.join(&prm.dumpfile);
        let (prefix, num, fresh) = parse_dump_name(&prm.dumpfile).ok_or_else(|| {
            Error::Input(format!(
                "{}: dumpfile '{}' is not named <prefix>_NNNNN or <prefix>_NNNNN.tmp",
                in_path.display(),
                prm.dumpfile
            ))
        })?;
        let mut eng = Engine::default();
        let (st, ph) = start(&dump_path, &prm, &mut eng)?;
        // with several ranks, rank 0 alone prints and writes files
        let root = crate::ranks::world().is_root();
        let quiet = opts.quiet || !root;
        if let Some(note) = crate::eos::warm_medium_note(&st, &prm)
            && !quiet
        {
            println!("{note}");
        }
        let ev_path = dir.join(prm.logfile.replace(".log", ".ev"));
        let sink_out = crate::io::sinkfile::SinkOutput::new(
            &dir,
            &prm.logfile,
            &prefix_of(&prm.dumpfile),
            prm.icreate_sinks > 0,
        );
        let out = Outputs {
            dir: dir.clone(),
            prefix,
            next_dump: if fresh { num } else { num + 1 },
            in_path: in_path.to_path_buf(),
            logfile_bumped: false,
            fresh,
        };
        let totals = eng.totals(&st);
        let census = eng.census(&st, prm.mu, prm.calc_erot);
        let ev = if root {
            let mut ev =
                EvWriter::create(&ev_path, &energies::labels(&st, &census, prm.calc_erot))?;
            ev.write(&energies::row(&st, &totals, &census, 0.0))?;
            Some(ev)
        } else {
            None
        };
        let summary = RunSummary {
            steps: 0,
            wall: 0.0,
            npart: eng.dist.as_ref().map_or(st.parts.len(), |d| d.n_total()),
            dumps: Vec::new(),
            final_time: st.time,
            timing: String::new(),
            tolv_iterations: 0,
            tolv_unconverged: 0,
            ind: None,
        };
        let now = Instant::now();
        Ok(Run {
            quiet,
            root,
            hp: prm.header_params(),
            tnext: 0.0,
            t_start: st.time,
            clock: Clock {
                wall0,
                steps0: now,
                last_print: now,
                paces: std::collections::VecDeque::from([(now, st.time)]),
                last_dump: now,
                per_dump: 0.0,
                full_dumps: 0,
            },
            prm,
            st,
            ph,
            eng,
            out,
            ev,
            sink_out,
            summary,
            nsteps: 0,
            updates_since_ev: 0,
            last_substep: None,
            limits: Default::default(),
            watch: Default::default(),
        })
    }

    /// Below this the run is at a time.
    fn eps(&self) -> f64 {
        1e-12 * self.prm.dtmax
    }

    /// The dump interval: dtmax, × nout when set.
    fn every(&self) -> f64 {
        dump_every(&self.prm)
    }

    /// Every particle is at the end of its step (always, with the global timestep).
    fn synced(&self) -> bool {
        self.eng.ind.as_ref().is_none_or(|i| i.synced())
    }

    /// One substep of the individual-timestep integrator in place of a step.
    fn advance_individual(&mut self) -> Result<(f64, &'static str)> {
        let (st, prm) = (&mut self.st, &self.prm);
        let sub = match self
            .eng
            .step_individual(st, prm, &self.ph, stops(prm, self.tnext))
        {
            Ok(s) => s,
            Err(e) => {
                let last = self.summary.dumps.last();
                return Err(crash(st, &self.eng, &self.hp, &self.out, last, e));
            }
        };
        *self.limits.entry(sub.why).or_insert(0) += 1;
        self.last_substep = Some(sub);
        Ok((sub.ds, sub.why))
    }

    /// The setup's dump (or, with `nmax = 0`, the derivatives' full dump), and the run goes on
    /// from it as a restart would. True if that is all (`nmax = 0`).
    fn first_dump(&mut self) -> Result<bool> {
        let fresh = self.out.fresh;
        if fresh || self.prm.nmax == 0 {
            self.write_dump(true)?;
        }
        if self.prm.nmax == 0 {
            self.summary.wall = self.clock.wall0.elapsed().as_secs_f64();
            return Ok(true);
        }
        if fresh {
            self.resume()?;
        }
        self.st.fresh_start = false;
        // dumps fall every dtmax (× nout) from the start and from each dump on
        self.tnext = self.st.time + self.every();
        self.clock.steps0 = Instant::now();
        Ok(false)
    }

    /// Choose dt (stopping at the dt floor with a diagnosis), take the step, write the sinks'
    /// line. Returns dt and the criterion that set it.
    fn advance(&mut self) -> Result<(f64, &'static str)> {
        if self.eng.ind.is_some() {
            let r = self.advance_individual()?;
            self.updates_since_ev += self.last_substep.map_or(0, |s| s.active) as u64;
            self.write_sinks()?;
            self.nsteps += 1;
            return Ok(r);
        }
        let (st, prm) = (&mut self.st, &self.prm);
        let (dtc, who, why) = self.eng.timestep(st, prm);
        let mut dt = dtc.min(self.tnext - st.time).min(prm.tmax - st.time);
        *self
            .limits
            .entry(if dt < dtc { "output time" } else { why })
            .or_insert(0) += 1;
        if !(dt.is_finite()) || dt <= 0.0 {
            dt = (self.tnext - st.time).min(prm.tmax - st.time);
        }
        if dtc < prm.dt_floor() {
            // (the least dt of every rank: every rank stops here)
            crate::ranks::world().failed_together();
            let e = Error::Run(crate::step::guard::dt_floor_message(
                st,
                &self.ph.sink,
                (dtc, who, why),
                prm.dt_floor(),
            ));
            return Err(self.crashed(e));
        }
        if let Err(e) = self.eng.step(st, prm, &self.ph, dt) {
            return Err(self.crashed(e));
        }
        self.updates_since_ev += self.summary.npart as u64;
        self.write_sinks()?;
        self.nsteps += 1;
        Ok((dt, why))
    }

    /// [`crash`] of this run's state.
    fn crashed(&mut self, e: Error) -> Error {
        let last = self.summary.dumps.last();
        crash(&self.st, &self.eng, &self.hp, &self.out, last, e)
    }

    /// The sinks' line of this step.
    fn write_sinks(&mut self) -> Result<()> {
        let st = &self.st;
        if self.ph.sinks && !st.sinks.is_empty() && self.root {
            self.eng.timers.start();
            self.sink_out.write(
                st.time,
                &st.sinks,
                &st.derived.sink_acc,
                &st.derived.sink_fss,
            )?;
            self.eng.timers.stop(Pass::Output);
        }
        Ok(())
    }

    /// The `.ev` line (when due, see `updates_since_ev`; at dumps and at the end) and the conservation
    /// watch. Returns (at a dump time, finished: tmax, nmax or rhofinal_cgs reached).
    fn record(&mut self, dt: f64) -> Result<(bool, bool)> {
        let (st, prm) = (&self.st, &self.prm);
        let at_dump = st.time >= self.tnext - self.eps();
        let rho_max = if prm.rhofinal_cgs > 0.0 {
            rho_max_cgs(st, self.eng.dist.as_ref().map(|d| d.own()))
        } else {
            0.0
        };
        let dense = prm.rhofinal_cgs > 0.0 && rho_max >= prm.rhofinal_cgs;
        if dense && !self.quiet {
            println!(
                "rho_max = {:.3e} g/cm^3 reached rhofinal_cgs = {:.3e}; stopping",
                rho_max, prm.rhofinal_cgs
            );
        }
        // (with individual timesteps a run stops early only where every particle is
        // synchronised, so that its last dump is a restart point)
        let finished = st.time >= prm.tmax - self.eps()
            || (self.synced() && ((prm.nmax > 0 && self.nsteps as i64 >= prm.nmax) || dense));
        if self.updates_since_ev as f64 >= 1.99 * self.summary.npart as f64 || at_dump || finished {
            self.eng.timers.start();
            // (distributed: both made across the ranks)
            let totals = self.eng.totals(st);
            let census = self.eng.census(st, prm.mu, prm.calc_erot);
            if let Some(ev) = &mut self.ev {
                ev.write(&energies::row(st, &totals, &census, dt))?;
            }
            // (with individual timesteps the totals are exact only where every particle is
            // synchronised: in between, a particle not updated since contributes the potential
            // of its last update, so the watch looks only there)
            if self.synced() && self.root {
                self.watch.check(st, &totals, &census, &self.ph, prm);
            }
            self.eng.timers.stop(Pass::Output);
            self.updates_since_ev = 0;
        }
        Ok((at_dump, finished))
    }

    /// Dumps: at dump times and at the end, full by dump number (so a restart keeps the same
    /// ones), the run going on from each full one as a restart would; and the wall-time limits.
    /// Returns true if the run must stop now (twallmax, nmaxdumps).
    fn dumps(&mut self, at_dump: bool, finished: bool) -> Result<bool> {
        // (with individual timesteps the wall-time limits act only where every particle is
        // synchronised)
        let synced = self.synced();
        let prm = &mut self.prm;
        let c = &mut self.clock;
        // (rank 0's clock for every rank, so that all stop at the same step)
        let mut clocks = [
            c.wall0.elapsed().as_secs_f64(),
            c.last_dump.elapsed().as_secs_f64(),
            c.per_dump,
        ];
        if prm.twallmax > 0.0 || prm.dtwallmax > 0.0 {
            crate::ranks::world().from_root(&mut clocks);
        }
        let [used, since_dump, per_dump] = clocks;
        c.per_dump = per_dump;
        // past twallmax between dumps, or longer than dtwallmax since the last dump, the state
        // goes to a full (restart) dump now
        let wall_over = synced && prm.twallmax > 0.0 && used > prm.twallmax;
        let interval_over = synced && prm.dtwallmax > 0.0 && since_dump > prm.dtwallmax;
        if !(at_dump || finished || wall_over || interval_over) {
            return Ok(false);
        }
        let mut full =
            finished || self.out.next_dump % prm.nfulldump == 0 || wall_over || interval_over;
        let mut stop = wall_over;
        // Phantom's rule (io_control's check_for_full_dump): stop at the last full dump that
        // fits into twallmax, judged by the wall time between the last two dumps; a small dump
        // after which the next might not fit becomes full, and so do all after it
        if prm.twallmax > 1.0 && at_dump && !finished && c.per_dump > 0.0 {
            if full {
                stop |= used + prm.nfulldump as f64 * c.per_dump > prm.twallmax;
            } else if used + 3.0 * c.per_dump > prm.twallmax {
                full = true;
                prm.nfulldump = 1;
                stop |= used + c.per_dump > prm.twallmax;
            }
        }
        if full {
            c.full_dumps += 1;
            stop |= prm.nmaxdumps > 0 && c.full_dumps >= prm.nmaxdumps;
        }
        self.write_dump(full)?;
        let c = &mut self.clock;
        c.per_dump = c.last_dump.elapsed().as_secs_f64();
        c.last_dump = Instant::now();
        if full && !finished && !stop {
            self.resume()?;
        }
        if at_dump {
            self.tnext = self.st.time + self.every();
        }
        Ok(stop)
    }

    /// The progress line (every 2 s of wall, at dumps and at the end): time and share of tmax,
    /// step and what set it, wall, an estimate to finish, particle-updates per second.
    fn progress_line(&mut self, dt: f64, why: &str, now_anyway: bool) {
        let c = &mut self.clock;
        if self.quiet || !(c.last_print.elapsed().as_secs_f64() > 2.0 || now_anyway) {
            return;
        }
        let st = &self.st;
        let w = c.steps0.elapsed().as_secs_f64();
        // the estimate to finish from the pace (simulated time per wall second) over the last
        // half minute: it follows a collapse's shrinking steps better than the mean over the
        // run, and one short spell of tiny steps does not dominate it
        let now = Instant::now();
        c.paces.push_back((now, st.time));
        while c.paces.len() > 2 && now.duration_since(c.paces[1].0).as_secs_f64() > 30.0 {
            c.paces.pop_front();
        }
        let (w0, t0) = c.paces[0];
        let pace = (st.time - t0) / now.duration_since(w0).as_secs_f64().max(1e-9);
        let togo = if pace > 0.0 {
            crate::timing::hms((self.prm.tmax - st.time).max(0.0) / pace)
        } else {
            "?".to_string()
        };
        let (updates, occupancy) = match (&self.eng.ind, &self.last_substep) {
            (Some(ind), Some(sub)) => (
                ind.stats.updates as f64,
                format!(
                    "  active {}/{} (bins {}-{})",
                    sub.active, sub.alive, sub.bins.0, sub.bins.1
                ),
            ),
            _ => (
                self.summary.npart as f64 * self.nsteps as f64,
                String::new(),
            ),
        };
        let ranks = crate::ranks::world();
        let split = if ranks.size() > 1 {
            format!(
                "  ranks {} (imbalance {:.1}%)",
                ranks.size(),
                100.0 * self.eng.balance.imbalance
            )
        } else {
            String::new()
        };
        println!(
            "t = {:<12.6e} {:>5.1}% of tmax  step {:>7}  dt = {:.3e} ({why}){occupancy}{split}  wall {:>8.1} s  ~{togo} to go  {:.3e} particle-updates/s",
            st.time,
            100.0 * progress(st, &self.prm, self.t_start),
            self.nsteps,
            dt,
            c.wall0.elapsed().as_secs_f64(),
            updates / w.max(1e-9)
        );
        c.last_print = Instant::now();
    }

    /// Why the run stopped before tmax, and how to go on.
    fn say_stopped(&self) {
        if self.quiet {
            return;
        }
        let prm = &self.prm;
        let why = if prm.nmaxdumps > 0 && self.clock.full_dumps >= prm.nmaxdumps {
            format!("nmaxdumps = {} full dumps written", prm.nmaxdumps)
        } else {
            format!(
                "wall-time limit twallmax = {:.0} s: the next dump would not fit",
                prm.twallmax
            )
        };
        println!(
            "{why}; stopping at t = {:.6e} (sph run {} continues from {})",
            self.st.time,
            self.out.in_path.display(),
            prm.dumpfile
        );
    }

    /// The summary, and the report printed at the end of a run.
    fn finish(mut self) -> RunSummary {
        // (every rank's time in the split passes, for the imbalance: a collective, so before
        // the quiet ranks return)
        let ranks = crate::ranks::world();
        let t = &self.eng.timers;
        let work =
            ranks.gather(&[t.get(Pass::Density) + t.get(Pass::Force) + t.get(Pass::Gravity)]);
        let peaks = ranks.gather(&[crate::io::fits::peak_memory().map_or(0.0, |b| b as f64)]);
        let (eng, nsteps) = (&self.eng, self.nsteps);
        let s = &mut self.summary;
        s.steps = nsteps;
        s.wall = self.clock.wall0.elapsed().as_secs_f64();
        s.final_time = self.st.time;
        s.timing = eng.timers.table(s.wall);
        s.tolv_iterations = eng.tolv_iterations;
        s.tolv_unconverged = eng.tolv_unconverged.0;
        s.ind = eng.ind.as_ref().map(|i| i.stats);
        if self.quiet {
            return self.summary;
        }
        let st = &self.st;
        if self.ph.sinks {
            let msink: f64 = st.sinks.iter().map(|s| s.mass.max(0.0)).sum::<f64>() + 0.0;
            println!(
                "sinks: {} ({} formed this run), total mass {:.6e}, {} particles accreted this run",
                st.sinks.len(),
                eng.created,
                msink,
                eng.accreted
            );
        }
        match &s.ind {
            Some(ind) => println!(
                "finished: {} substeps (individual timesteps), {} particles, {:.2} s wall, {} particle updates ({:.1}% active on average, {} woken), {:.3e} particle-updates/s",
                nsteps,
                s.npart,
                s.wall,
                ind.updates,
                100.0 * ind.updates as f64 / (ind.alive as f64).max(1.0),
                ind.woken,
                ind.updates as f64 / s.wall.max(1e-9)
            ),
            None => println!(
                "finished: {} steps, {} particles, {:.2} s wall, {:.3e} particle-updates/s",
                nsteps,
                s.npart,
                s.wall,
                s.npart as f64 * nsteps as f64 / s.wall.max(1e-9)
            ),
        }
        if nsteps > 0 {
            let by: Vec<String> = self
                .limits
                .iter()
                .map(|(k, v)| format!("{k} {:.1}%", 100.0 * *v as f64 / nsteps as f64))
                .collect();
            println!("timestep set by: {}", by.join(", "));
            if eng.tolv_iterations > 0 {
                println!(
                    "velocity iterations on tolv: {} beyond the first",
                    eng.tolv_iterations
                );
            }
            let (nu, (tu, eu)) = eng.tolv_unconverged;
            if nu > 0 {
                println!(
                    "warning: in {nu} steps the velocity iterations stopped above tolv = {} (not contracting; the first at t = {tu:.6e}, error {eu:.3e}); the steps after were shortened by the tolv criterion",
                    self.prm.tolv
                );
            }
            if eng.substeps > 0 {
                println!(
                    "sink substeps: {} ({:.2} per step)",
                    eng.substeps,
                    eng.substeps as f64 / nsteps as f64
                );
            }
        }
        println!("{}", eng.timers.table(s.wall));
        if eng.dist.is_some() {
            println!(
                "distributed memory: each rank read its share of the dump and held its own particles and the halo its kernels reach ({} halo choices redone for h grown past them or particles drifted out of them)",
                eng.halo_rechosen
            );
        }
        if peaks.iter().all(|&b| b > 0.0) {
            let each: Vec<String> = peaks
                .iter()
                .map(|&b| crate::io::fits::size(b as u64))
                .collect();
            let most = peaks.iter().fold(0.0, |m: f64, &b| m.max(b));
            let per = most / s.npart.max(1) as f64;
            if peaks.len() > 1 {
                println!(
                    "peak memory of each rank: {} (the largest: {per:.0} bytes a particle of the run, {:.0} a particle of a rank's even share)",
                    each.join(", "),
                    per * peaks.len() as f64
                );
            } else {
                println!("peak memory: {} ({per:.0} bytes a particle)", each[0]);
            }
        }
        if ranks.size() > 1 {
            // (rank 0's own figures: the shares are even, so the others' are alike)
            let x = ranks.stats();
            let mean = work.iter().sum::<f64>() / work.len() as f64;
            let max = work.iter().fold(0.0, |m: f64, &w| m.max(w));
            println!(
                "ranks' work in the split passes: {:?} s, the slowest {:.1}% above the mean",
                work.iter()
                    .map(|w| (w * 1000.0).round() / 1000.0)
                    .collect::<Vec<_>>(),
                100.0 * (max / mean.max(1e-12) - 1.0)
            );
            println!(
                "ranks: {}, {} thread(s) each; rank 0 spent {:.3} s in the exchanges ({:.1}% of the wall; of it {:.3} s waiting for the slowest rank) and sent {:.3e} bytes, {:.3e} a step",
                ranks.size(),
                rayon::current_num_threads(),
                x.exchange,
                100.0 * x.exchange / s.wall.max(1e-9),
                x.waiting,
                x.bytes_sent as f64,
                x.bytes_sent as f64 / (nsteps.max(1)) as f64
            );
        }
        self.summary
    }

    fn write_dump(&mut self, full: bool) -> Result<()> {
        write_dump(
            &mut self.st,
            &mut self.prm,
            &self.hp,
            &mut self.out,
            full,
            &mut self.summary,
            &mut self.eng,
        )
    }

    fn resume(&mut self) -> Result<()> {
        (self.st, self.ph, self.hp) = resume(
            &mut self.st,
            &mut self.prm,
            &self.out,
            &self.summary,
            &mut self.eng,
        )?;
        Ok(())
    }
}

/// The dump interval: dtmax, × nout when set.
fn dump_every(prm: &Params) -> f64 {
    prm.dtmax * if prm.nout > 0 { prm.nout as f64 } else { 1.0 }
}

/// Where the individual-timestep integrator's blocks end, the next dump being at `tnext`.
fn stops(prm: &Params, tnext: f64) -> Stops {
    Stops {
        dtmax: prm.dtmax,
        tnext,
        every: dump_every(prm),
        tmax: prm.tmax,
    }
}

/// The share of the run from its start to tmax done.
fn progress(st: &State, prm: &Params, t_start: f64) -> f64 {
    if prm.tmax > t_start {
        ((st.time - t_start) / (prm.tmax - t_start)).clamp(0.0, 1.0)
    } else {
        1.0
    }
}

/// The largest density of a moving gas particle, g cm⁻³ (distributed: of every rank's `own`).
fn rho_max_cgs(st: &State, own: Option<std::ops::Range<usize>>) -> f64 {
    let p = &st.parts;
    let rho = &st.derived.rho;
    let mut m = own
        .clone()
        .unwrap_or(0..p.len())
        .filter(|&i| p.is_live_gas(i))
        .map(|i| rho[i])
        .fold(0.0, f64::max);
    if own.is_some() {
        let mut x = [-m];
        crate::domains::comm::Collective::min_f64(crate::ranks::world(), &mut x);
        m = -x[0];
    }
    m * st.units.unit_density()
}

/// After a full dump: read back the `.in` and the dump just written and start from them, so
/// that the run goes on exactly as `sph run` restarted from that dump would (values the dump
/// holds in single precision, and the switch's memory of the last step, are the same either
/// way): a run killed after this point and restarted is bit-identical to one never stopped.
fn resume(
    st: &mut State,
    prm: &mut Params,
    out: &Outputs,
    summary: &RunSummary,
    eng: &mut Engine,
) -> Result<(State, Physics, HeaderParams)> {
    // the state being replaced goes first: two at once would double the run's peak memory
    st.parts = Default::default();
    st.derived = Default::default();
    *prm = Params::read(&out.in_path)?;
    let dump = summary
        .dumps
        .last()
        .ok_or_else(|| Error::Run("no dump to resume from".into()))?;
    let (st, ph) = start(dump, prm, eng)?;
    Ok((st, ph, prm.header_params()))
}

fn write_dump(
    st: &mut State,
    prm: &mut Params,
    hp: &HeaderParams,
    out: &mut Outputs,
    full: bool,
    summary: &mut RunSummary,
    eng: &mut Engine,
) -> Result<()> {
    eng.timers.start();
    if let Some(ind) = &eng.ind {
        st.derived.dtstep = ind.steps();
    }
    let name = dump_name(&out.prefix, out.next_dump);
    st.idumpfile = out.next_dump;
    let path = out.dir.join(&name);
    let ranks = crate::ranks::world();
    write_state(st, eng, hp, full, &path)?;
    summary.dumps.push(path);
    out.next_dump += 1;
    if full {
        // Phantom rewrites the .in after a full dump so that a rerun restarts from it
        prm.dumpfile = name;
        if !out.logfile_bumped {
            prm.logfile = bump_logfile(&prm.logfile);
            out.logfile_bumped = true;
        }
        let layout = InLayout {
            gravity: st.gravity,
            sinks_section: st.gravity || !st.sinks.is_empty(),
        };
        if ranks.is_root() {
            atomic::write(
                &out.in_path,
                prm.to_in_string(layout, &timestamp()).as_bytes(),
            )?;
        }
    }
    // (the other ranks read the dump and the .in back on going on past it)
    ranks.barrier();
    eng.timers.stop(Pass::Output);
    Ok(())
}
