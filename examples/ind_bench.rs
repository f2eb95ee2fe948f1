//! Cost of an individual-timestep substep against the share of particles active on it (issue 16
//! item 5): `cargo run --release --example ind_bench -- IN [reps]`, IN a `.in` naming a dump (e.g.
//! Phantom's r2sphere t = 0 dump with its `.in`). For 100%, 10%, 1% and 0.1% active — the
//! densest particles (as a collapse makes them: one clump) and a random choice (the worst case:
//! one active particle per tree leaf) — one substep (drift, prediction, density, force, gravity,
//! kicks, bins) is timed, best of `reps`, and its cost per active particle compared with the
//! all-active step's.
use sph::params::Params;
use sph::rng::XorShift;
use sph::step::Engine;
use sph::step::individual::Stops;
use std::time::Instant;

fn main() {
    // on a worker of the pool, as `sph run` (see cli::main_with)
    rayon::scope(|_| bench());
}

fn bench() {
    let a: Vec<String> = std::env::args().collect();
    let inp = std::path::Path::new(a.get(1).expect("usage: ind_bench IN [reps]"));
    let reps: usize = a.get(2).map_or(5, |s| s.parse().unwrap());
    let prm = Params::read(inp).unwrap();
    let dump = inp.parent().unwrap().join(&prm.dumpfile);
    // the run's own start (from the dump: h–ρ, forces; with individual timesteps, the bins)
    let load_with = |ind: bool| {
        let mut prm = prm.clone();
        prm.ind_timesteps = ind;
        let mut eng = Engine::default();
        let (st, ph) = sph::simulation::start(&dump, &prm, &mut eng).unwrap();
        (st, ph, eng)
    };
    let load = || load_with(false);
    let stops = |t: f64| Stops {
        dtmax: prm.dtmax,
        tnext: t,
        every: prm.dtmax,
        tmax: prm.tmax,
    };
    let n = load().0.parts.len();
    println!(
        "{n} particles from {}, {} threads",
        dump.display(),
        rayon::current_num_threads()
    );
    // the global step, for reference
    let mut best_global = f64::INFINITY;
    for _ in 0..reps {
        let (mut st, ph, mut eng) = load();
        let (dt, _, _) = eng.timestep(&st, &prm);
        let t0 = Instant::now();
        eng.step(&mut st, &prm, &ph, dt).unwrap();
        best_global = best_global.min(t0.elapsed().as_secs_f64());
    }
    println!(
        "global step (all {n} particles): {:.4} s = {:.3} us per particle update",
        best_global,
        1e6 * best_global / n as f64
    );
    println!("| active | choice | substep [s] | per active update [us] | / all-active |");
    println!("|---|---|---|---|---|");
    let fracs: Vec<f64> = std::env::var("IND_BENCH_FRAC")
        .map_or(vec![1.0, 0.1, 0.01, 0.001], |v| {
            v.split(',').map(|x| x.parse().unwrap()).collect()
        });
    let mut cases: Vec<(f64, &str)> = Vec::new();
    for &frac in &fracs {
        for choice in ["densest", "random"] {
            if frac == 1.0 && choice == "random" {
                continue;
            }
            // (IND_BENCH_CHOICE: only the densest or only the random choice)
            if std::env::var("IND_BENCH_CHOICE").is_ok_and(|c| c != choice) {
                continue;
            }
            cases.push((frac, choice));
        }
    }
    // the cases taken in turn within each repetition, so that every row's best is taken over
    // the same stretch of the machine's load (on a shared VM the load changes by tens of per
    // cent within minutes, and the rows are compared with each other)
    // (IND_BENCH_REPEAT: the same substep again, for a profiler or a steadier mean: the time
    // reported is then per substep; IND_BENCH_PASSES: each case's pass table)
    let repeat: usize = std::env::var("IND_BENCH_REPEAT").map_or(0, |v| v.parse().unwrap());
    let passes = std::env::var("IND_BENCH_PASSES").is_ok();
    let mut best = vec![f64::INFINITY; cases.len()];
    let mut nact = vec![0usize; cases.len()];
    for _ in 0..reps {
        for (c, &(frac, choice)) in cases.iter().enumerate() {
            let (mut st, ph, mut eng) = load_with(true);
            let t = st.time;
            // the chosen particles on bin 10, the rest on bin 0: the first substep updates
            // just the chosen ones
            let k = (frac * n as f64).round().max(1.0) as usize;
            let mut order: Vec<usize> = (0..n).collect();
            if choice == "densest" {
                let rho = &st.derived.rho;
                order.sort_by(|&i, &j| rho[j].total_cmp(&rho[i]).then(i.cmp(&j)));
            } else {
                let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
                for i in (1..n).rev() {
                    let j = ((rng.next_f64() * (i + 1) as f64) as usize).min(i);
                    order.swap(i, j);
                }
            }
            let ind = eng.ind.as_mut().unwrap();
            ind.ibin.iter_mut().for_each(|b| *b = 0);
            for &i in &order[..k] {
                ind.ibin[i] = 10;
            }
            ind.nbinmax = 10;
            eng.timers = Default::default();
            let t0 = Instant::now();
            let mut sub = eng.step_individual(&mut st, &prm, &ph, stops(t)).unwrap();
            for _ in 0..repeat {
                let ind = eng.ind.as_mut().unwrap();
                ind.rewind_for_bench();
                sub = eng.step_individual(&mut st, &prm, &ph, stops(t)).unwrap();
            }
            let w = t0.elapsed().as_secs_f64() / (1 + repeat) as f64;
            best[c] = best[c].min(w);
            nact[c] = sub.active;
            if passes {
                eprintln!("{frac} {choice}\n{}", eng.timers.table(w));
            }
        }
    }
    let all_active = cases
        .iter()
        .position(|&(f, _)| f == 1.0)
        .map_or(f64::NAN, |c| best[c] / nact[c] as f64);
    for (c, &(frac, choice)) in cases.iter().enumerate() {
        let per = best[c] / nact[c] as f64;
        println!(
            "| {:.1}% ({}) | {choice} | {:.5} | {:.3} | {:.2} |",
            100.0 * frac,
            nact[c],
            best[c],
            1e6 * per,
            per / all_active
        );
    }
}
