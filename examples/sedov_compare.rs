//! The Sedov blast with both integrators (issue 16): shock radius against the similarity
//! solution, energy and momentum drift, steps, particle updates and wall time. By hand:
//!
//!     cargo run --release --example sedov_compare -- NX [global|ind|both]
//!
//! (NX = 32: 46 080 particles; NX = 41: 98 400, SWIFT's comparison run).
use sph::energies::totals;
use sph::io::snapshot::read_state;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let nx = a.first().cloned().unwrap_or_else(|| "32".into());
    let which = a.get(1).cloned().unwrap_or_else(|| "both".into());
    for ind in [false, true] {
        if (ind && which == "global") || (!ind && which == "ind") {
            continue;
        }
        let dir = std::path::Path::new("examples/output").join(format!(
            "sedov_nx{nx}_{}",
            if ind { "ind" } else { "global" }
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let f = sph::setup::setup_with_overrides("sedov", &dir.join("s"), &[("nx", &nx)]).unwrap();
        if ind {
            let mut t = std::fs::read_to_string(&f.infile).unwrap();
            t += "\n       ind_timesteps =           T    ! individual timesteps\n";
            std::fs::write(&f.infile, t).unwrap();
        }
        let s =
            sph::simulation::run(&f.infile, &sph::simulation::RunOptions { quiet: true }).unwrap();
        let st = read_state(s.dumps.last().unwrap()).unwrap();
        let st0 = read_state(&s.dumps[0]).unwrap();
        let (t0, t1) = (totals(&st0), totals(&st));
        let p = &st.parts;
        let sum_mv: f64 = (0..p.len()).map(|i| p.mass(i) * p.vel[i].norm()).sum();
        // the shock: density-weighted mean radius of the densest 1% (as tests/common)
        let mut r: Vec<(f64, f64)> = (0..p.len())
            .map(|i| (st.rho_from_h(i), p.pos[i].norm()))
            .collect();
        r.sort_by(|a, b| b.0.total_cmp(&a.0));
        let top = &r[..(p.len() / 100).max(1)];
        let rs = top.iter().map(|x| x.0 * x.1).sum::<f64>() / top.iter().map(|x| x.0).sum::<f64>();
        let rst = sph::exact::sedov::radius(1.0, 1.0, st.time, 5.0 / 3.0);
        let updates = s.ind.map_or(s.steps * s.npart as u64, |i| i.updates);
        println!(
            "Sedov nx={nx} ({} particles), {}: R {:+.2}%, dE/E {:+.2e}, |P|/sum m|v| {:.1e}, {} steps, {:.3e} particle updates, {:.1} s",
            s.npart,
            if ind { "individual" } else { "global" },
            100.0 * (rs / rst - 1.0),
            (t1.etot - t0.etot) / t0.etot,
            t1.totmom() / sum_mv,
            s.steps,
            updates as f64,
            s.wall
        );
    }
}
