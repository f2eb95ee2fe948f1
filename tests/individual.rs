//! Issue 16: individual timesteps (`ind_timesteps = T`). The strong Sedov blast against the
//! global integrator with and without the limiter, the same answers on 1 and 2 threads and
//! after kill -9, and a collapse with a sink.

mod common;
use sph::energies::totals;
use sph::exact::sedov;
use sph::io::snapshot::read_state;
use sph::simulation::{RunSummary, run};
use std::path::{Path, PathBuf};

/// What a Sedov run ends with: shock radius relative to the similarity solution − 1, the
/// energy drift, |P| / Σ m|v|, and the run's summary.
struct Blast {
    radius_err: f64,
    de: f64,
    mom: f64,
    /// The densest particle's ρ (from its h), the shell's peak.
    rho_max: f64,
    s: RunSummary,
}

fn blast(name: &str, nx: &str, keys: &[&str]) -> Blast {
    let dir = common::scratch(name);
    let inp = common::setup_scene(&dir, "sedov", "blast", &[("nx", nx), ("dtmax", "0.01")]);
    common::add_keys(&inp, keys);
    let s = run(&inp, &common::quiet()).unwrap();
    let st = read_state(s.dumps.last().unwrap()).unwrap();
    let st0 = read_state(&s.dumps[0]).unwrap();
    let (t0, t1) = (totals(&st0), totals(&st));
    let p = &st.parts;
    let sum_mv: f64 = (0..p.len()).map(|i| p.mass(i) * p.vel[i].norm()).sum();
    let rs = common::shock_radius(&st);
    let rst = sedov::radius(1.0, 1.0, st.time, 5.0 / 3.0);
    let rho_max = (0..p.len())
        .filter(|&i| p.h[i] > 0.0)
        .map(|i| p.mass(i) * (st.hfact / p.h[i]).powi(3))
        .fold(0.0, f64::max);
    let b = Blast {
        radius_err: rs / rst - 1.0,
        de: (t1.etot - t0.etot) / t0.etot,
        mom: t1.totmom() / sum_mv,
        rho_max,
        s,
    };
    let updates = b.s.ind.map_or(b.s.steps * b.s.npart as u64, |i| i.updates);
    eprintln!(
        "{name}: R {:+.2}%, dE/E {:.2e}, |P|/sum m|v| {:.2e}, rho_max {:.3}, {} steps, {updates} particle updates, {:.1} s",
        100.0 * b.radius_err,
        b.de,
        b.mom,
        b.rho_max,
        b.s.steps,
        b.s.wall
    );
    b
}

#[test]
fn strong_blast_matches_the_global_integrator_only_with_the_limiter() {
    let global = blast("ind-sedov-global", "24", &[]);
    // the limiter alone (the energy-error limit, which costs particle updates of its own, is
    // the subject of the last part)
    let ind = blast(
        "ind-sedov-ind",
        "24",
        &["ind_timesteps = T", "ind_tol_energy = 0"],
    );
    let bare = blast(
        "ind-sedov-nolimiter",
        "24",
        &["ind_timesteps = T", "ind_limiter = F", "ind_tol_energy = 0"],
    );
    let gi = global.s.steps * global.s.npart as u64;
    let ii = ind.s.ind.unwrap().updates;
    // with the limiter: the global integrator's answer for fewer particle updates
    assert!(
        (ind.radius_err - global.radius_err).abs() < 0.01,
        "shock radius {:+.3}% against the global integrator's {:+.3}%",
        100.0 * ind.radius_err,
        100.0 * global.radius_err
    );
    assert!(ind.radius_err.abs() < 0.02, "radius {}", ind.radius_err);
    assert!(ind.de.abs() < 2e-3, "energy drift {}", ind.de);
    assert!(ii < gi / 2, "{ii} particle updates against {gi}");
    assert!(ind.mom < 2e-5, "momentum {:.2e}", ind.mom);
    // without it the shock reaches particles on long steps before their step ends: they are
    // pushed only after it has passed, and energy and momentum are an order of magnitude
    // further from conserved
    assert!(
        bare.de.abs() > 5.0 * ind.de.abs() && bare.de.abs() > 2e-3,
        "without the limiter dE/E = {:.2e} (with it {:.2e})",
        bare.de,
        ind.de
    );
    assert!(
        bare.mom > 5.0 * ind.mom,
        "without the limiter |P|/sum m|v| = {:.2e} (with it {:.2e})",
        bare.mom,
        ind.mom
    );
    // the defaults, with the per-particle energy-error limit (`ind_tol_energy`): the energy
    // within twice the global integrator's drift (issue 16), still for fewer particle updates
    let full = blast("ind-sedov-ind-energy", "24", &["ind_timesteps = T"]);
    let fi = full.s.ind.unwrap().updates;
    assert!(
        full.de.abs() <= 2.0 * global.de.abs(),
        "energy drift {:.2e} against the global integrator's {:.2e}",
        full.de,
        global.de
    );
    assert!(fi < gi, "{fi} particle updates against {gi}");
    assert!(
        (full.radius_err - global.radius_err).abs() < 0.01,
        "shock radius {:+.3}% against the global integrator's {:+.3}%",
        100.0 * full.radius_err,
        100.0 * global.radius_err
    );
}

/// Set up a scene with sph keys added and run it on a pool of `threads` threads; the last dump
/// (file id cleared) and the `.ev` text.
fn on_threads(
    threads: usize,
    scene: &str,
    overrides: &[(&str, &str)],
    keys: &[&str],
) -> (sph::io::dump::Dump, String, PathBuf) {
    let dir = common::scratch(&format!("ind-{scene}-threads{threads}"));
    let inp = common::setup_scene(&dir, scene, "s", overrides);
    common::add_keys(&inp, keys);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let s = pool.install(|| run(&inp, &common::quiet()).unwrap());
    let mut d = sph::io::snapshot::read_dump(s.dumps.last().unwrap()).unwrap();
    d.fileid.clear();
    let ev = std::fs::read_to_string(dir.join("s01.ev")).unwrap();
    (d, ev, dir)
}

#[test]
fn individual_steps_are_thread_independent() {
    let keys = ["ind_timesteps = T"];
    let sedov = [("nx", "16"), ("tmax", "0.03"), ("dtmax", "0.01")];
    let (d1, ev1, _) = on_threads(1, "sedov", &sedov, &keys);
    let (d2, ev2, _) = on_threads(2, "sedov", &sedov, &keys);
    assert!(d1 == d2, "sedov: dumps differ between 1 and 2 threads");
    assert_eq!(ev1, ev2, "sedov: .ev files differ between 1 and 2 threads");
}

#[test]
fn collapse_with_a_sink_is_thread_independent_and_conserves_mass() {
    let over = [
        ("n_particles", "2500"),
        ("tmax_tff", "0.05"),
        ("dtmax_tff", "0.025"),
    ];
    let keys = ["ind_timesteps = T"];
    let (d1, ev1, dir1) = on_threads(1, "r2sphere", &over, &keys);
    let (d2, ev2, dir2) = on_threads(2, "r2sphere", &over, &keys);
    assert!(d1 == d2, "r2sphere: dumps differ between 1 and 2 threads");
    assert_eq!(
        ev1, ev2,
        "r2sphere: .ev files differ between 1 and 2 threads"
    );
    let sink = |d: &Path| std::fs::read_to_string(d.join("s01.sink")).unwrap();
    assert_eq!(
        sink(&dir1),
        sink(&dir2),
        ".sink differs between 1 and 2 threads"
    );
    let rows = sph::io::sinkfile::read(&dir2.join("s01.sink")).unwrap();
    assert!(!rows.is_empty(), "no sink formed");
    let last = read_state(&dir2.join("s_00002")).unwrap();
    let first = read_state(&dir2.join("s_00000")).unwrap();
    let (m0, m1) = (common::total_mass(&first), common::total_mass(&last));
    assert!(((m1 - m0) / m0).abs() <= 1e-14, "total mass {m0} -> {m1}");
    assert_eq!(last.sinks.len(), 1);
    let accreted = last.parts.h.iter().filter(|&&h| h < 0.0).count() as f64;
    let ms = last.sinks[0].mass;
    assert!((ms - accreted * last.parts.massoftype[0]).abs() <= 1e-12 * ms);
    // the .ev's gravitational energy between synchronised times: each particle not active
    // contributes the self-gravity of its last update and the sinks' potential at its current
    // position (it once added the sinks' part again at every substep: epot 3x too deep)
    let ev = sph::io::ev::read(&dir2.join("s01.ev")).unwrap();
    let (t, epot) = (ev.column("time").unwrap(), ev.column("epot").unwrap());
    let tform = rows[0].1[0];
    // (dumps every dtmax, the block length)
    let dtmax = read_state(&dir2.join("s_00001")).unwrap().time;
    let mid = (1..t.len())
        .filter(|&k| t[k] > tform && ((t[k] / dtmax) - (t[k] / dtmax).round()).abs() > 1e-6)
        .count();
    assert!(
        mid >= 3,
        "only {mid} .ev lines between synchronised times after the sink formed"
    );
    for k in 1..t.len() {
        let jump = (epot[k] - epot[k - 1]).abs() / epot[k - 1].abs();
        assert!(
            jump < 0.02,
            "epot {:.6e} -> {:.6e} between t = {:.4e} and {:.4e}",
            epot[k - 1],
            epot[k],
            t[k - 1],
            t[k]
        );
    }
    eprintln!(
        "r2sphere 2500, individual steps: sink {:.4e} Msun, {} accreted",
        ms * last.units.umass / sph::units::SOLARM,
        accreted
    );
}

#[test]
fn sod_errors_match_the_global_integrators() {
    let l1 = |name: &str, keys: &[&str]| {
        let dir = common::scratch(name);
        let inp = common::setup_scene(&dir, "sod", "sod", &[("nx", "64"), ("dtmax", "0.1")]);
        common::add_keys(&inp, keys);
        let s = run(&inp, &common::quiet()).unwrap();
        let st = read_state(s.dumps.last().unwrap()).unwrap();
        assert!((st.time - 0.2).abs() < 1e-12);
        let e = sph::exact::riemann::l1_errors(
            &st,
            &sph::exact::riemann::Riemann::sod(5.0 / 3.0),
            -0.4,
            0.4,
        );
        let updates = s.ind.map_or(s.steps * s.npart as u64, |i| i.updates);
        eprintln!(
            "{name}: L1 rho {:.4e} vx {:.4e} P {:.4e}, {} steps, {updates} updates, {:.1} s",
            e[0], e[1], e[2], s.steps, s.wall
        );
        e
    };
    let g = l1("ind-sod-global", &[]);
    let i = l1("ind-sod-ind", &["ind_timesteps = T"]);
    for k in 0..3 {
        assert!(
            i[k] <= 1.05 * g[k],
            "L1 {k}: {:.4e} against the global integrator's {:.4e}",
            i[k],
            g[k]
        );
    }
}

#[test]
fn kill_9_then_rerun_is_bit_identical_with_individual_steps() {
    let setup = |name: &str| {
        let dir = common::scratch(name);
        let inp = common::setup_scene(
            &dir,
            "sedov",
            "s",
            &[("nx", "20"), ("tmax", "0.06"), ("dtmax", "0.01")],
        );
        common::add_keys(&inp, &["ind_timesteps = T"]);
        (dir, inp)
    };
    let (a, inp_a) = setup("ind-kill-a");
    common::ok(common::sph().arg("run").arg("-q").arg(&inp_a));
    let (b, inp_b) = setup("ind-kill-b");
    common::run_and_kill_at(&b, &inp_b, "s_00002", "s_00006");
    common::ok(common::sph().arg("run").arg("-q").arg(&inp_b));
    common::assert_same_dumps(&a, &b, "s", 3..=6);
    // the dumps carry each particle's step (Phantom's `dt`), and steps differ
    let st = read_state(&a.join("s_00003")).unwrap();
    let dt = &st.derived.dtstep;
    assert_eq!(dt.len(), st.parts.len());
    let (lo, hi) = dt
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
    assert!(hi >= 4.0 * lo, "steps {lo:e}..{hi:e}");
}

/// The largest |ΔE/E| of an Evrard run over the `.ev` rows at its dump times (every 0.1: the
/// synchronised steps, where every particle's energy is current), and the particle updates.
fn evrard_drift(name: &str, keys: &[&str]) -> (f64, u64) {
    let dir = common::scratch(name);
    let inp = common::setup_scene(
        &dir,
        "evrard",
        "ev",
        &[("n_particles", "3000"), ("dtmax", "0.1")],
    );
    common::add_keys(&inp, keys);
    let s = run(&inp, &common::quiet()).unwrap();
    assert!((s.final_time - 3.0).abs() < 1e-9);
    let ev = sph::io::ev::read(&dir.join("ev01.ev")).unwrap();
    let col = |name: &str| ev.labels.iter().position(|l| l == name).unwrap();
    let (ct, ce) = (col("time"), col("etot"));
    let e0 = ev.rows[0][ce];
    let worst = ev
        .rows
        .iter()
        .filter(|r| ((r[ct] * 10.0).round() - r[ct] * 10.0).abs() < 1e-6)
        .map(|r| ((r[ce] - e0) / e0).abs())
        .fold(0.0, f64::max);
    let updates = s.ind.map_or(s.steps * s.npart as u64, |i| i.updates);
    eprintln!("{name}: max |dE/E| {worst:.3e} at the dump times, {updates} particle updates");
    (worst, updates)
}

/// Issue 16 item 6: Evrard's energy with individual steps within twice the global integrator's
/// drift (the collapse's bounds on both terms of KDK's energy offset and the hysteresis of moves
/// to longer bins: step/individual.rs).
#[test]
fn evrard_energy_is_within_twice_the_global_integrators_drift() {
    let (global, _) = evrard_drift("evrard-global", &[]);
    let (ind, _) = evrard_drift("evrard-ind", &["ind_timesteps = T"]);
    assert!(
        ind < 2.0 * global,
        "individual {ind:.3e} against global {global:.3e}"
    );
}
