//! Sink particles on the main job: a small r2sphere collapse forms a sink that grows, with mass
//! conserved exactly and the same result on 1 and 2 threads; Phantom's own dump holding a sink
//! and accreted particles runs on.

mod common;
use sph::io::snapshot::read_state;

/// N ≈ 2 500 isothermal r2sphere to 6.5 kyr. At N ≈ 33k Phantom's sink forms at 1.49 kyr (and
/// ours at N = 6 000 at 2.3 kyr); coarser resolution resolves the collapse later, so at this N
/// we expect formation between 1.5 and 5 kyr.
#[test]
fn small_r2sphere_forms_a_growing_sink_on_any_thread_count() {
    let over = [
        ("n_particles", "2500"),
        ("tmax_tff", "0.05"),
        ("dtmax_tff", "0.025"),
    ];
    common::assert_thread_independent("r2sphere", "cl", &over);

    let dir =
        std::env::temp_dir().join(format!("sph-test-r2sphere-threads2-{}", std::process::id()));
    let sinkfile = std::fs::read_to_string(dir.join("cl01.sink")).unwrap();
    let dir1 =
        std::env::temp_dir().join(format!("sph-test-r2sphere-threads1-{}", std::process::id()));
    assert_eq!(
        sinkfile,
        std::fs::read_to_string(dir1.join("cl01.sink")).unwrap(),
        ".sink differs between 1 and 2 threads"
    );
    let rows = sph::io::sinkfile::read(&dir.join("cl01.sink")).unwrap();
    assert!(!rows.is_empty(), "no sink formed");
    let yr =
        sph::units::Units::with_g_one(sph::units::AU, sph::units::SOLARM).utime / sph::units::YEAR;
    let t_form = rows[0].1[0] * yr;
    eprintln!(
        "sink formed at {:.3} kyr with {:.4e} Msun; {:.4e} Msun at {:.3} kyr ({} lines)",
        t_form / 1e3,
        rows[0].1[4],
        rows.last().unwrap().1[4],
        rows.last().unwrap().1[0] * yr / 1e3,
        rows.len()
    );
    assert!(
        (1.5e3..5e3).contains(&t_form),
        "sink formed at {t_form:.0} yr"
    );
    for w in rows.windows(2) {
        assert!(
            w[1].1[4] >= w[0].1[4],
            "sink mass fell: {:?} -> {:?}",
            w[0].1,
            w[1].1
        );
    }
    assert!(
        rows.last().unwrap().1[4] > 2.0 * rows[0].1[4],
        "the sink hardly grew"
    );

    let dumps: Vec<_> = (0..=2).map(|k| dir.join(format!("cl_{k:05}"))).collect();
    let m0 = common::total_mass(&read_state(&dumps[0]).unwrap());
    let last = read_state(&dumps[2]).unwrap();
    let m1 = common::total_mass(&last);
    assert_eq!(last.sinks.len(), 1);
    assert!(((m1 - m0) / m0).abs() <= 1e-14, "total mass {m0} -> {m1}");
    // the sink's mass is the particles it took
    let accreted = last.parts.h.iter().filter(|&&h| h < 0.0).count() as f64;
    let ms = last.sinks[0].mass;
    assert!((ms - accreted * last.parts.massoftype[0]).abs() <= 1e-12 * ms);
}

/// Phantom's dump 8 of its r2sphere run (one sink of 0.1157 Msun, 1 897 accreted particles)
/// with its own `.in` runs on: the sink keeps accreting and mass is conserved.
#[test]
fn phantom_dump_with_a_sink_runs_on() {
    let Some(r) = common::reference_dir() else {
        return;
    };
    let dir = common::scratch("phantom-sink");
    std::fs::copy(
        r.join("r2sphere_n30k_dump00008_sink"),
        dir.join("r2sphere_00008"),
    )
    .unwrap();
    let text = std::fs::read_to_string(r.join("r2sphere_n30k_after_run.in"))
        .unwrap()
        .lines()
        .map(|l| {
            let k = l.split('=').next().unwrap_or("").trim();
            match k {
                "dumpfile" => "dumpfile = r2sphere_00008".to_string(),
                "nmax" => "nmax = 10".to_string(),
                _ => l.to_string(),
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let inp = dir.join("r2sphere.in");
    std::fs::write(&inp, text).unwrap();
    let start = read_state(&dir.join("r2sphere_00008")).unwrap();
    assert_eq!(start.sinks.len(), 1);
    let s = sph::simulation::run(&inp, &common::quiet()).unwrap();
    assert_eq!(s.steps, 10);
    let end = read_state(s.dumps.last().unwrap()).unwrap();
    let (m0, m1) = (common::total_mass(&start), common::total_mass(&end));
    assert!(((m1 - m0) / m0).abs() <= 1e-13, "total mass {m0} -> {m1}");
    // the sink keeps accreting
    assert!(end.sinks[0].mass > start.sinks[0].mass);
    // the timing table of a sink run counts each second once: the passes (accretion and the
    // sinks' field inside the integration, a derivative pass inside a step) add up to no more
    // than the run's wall time, and the sinks' share is there
    let secs: Vec<(String, f64)> = s
        .timing
        .lines()
        .skip(1)
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            (w[0].to_string(), w[1].parse().unwrap())
        })
        .collect();
    let get = |k: &str| secs.iter().find(|x| x.0 == k).unwrap().1;
    let passes: f64 = secs
        .iter()
        .filter(|x| x.0 != "other" && x.0 != "total")
        .map(|x| x.1)
        .sum();
    assert!(
        passes <= get("total") + 2e-3,
        "passes {passes} s > wall {} s:\n{}",
        get("total"),
        s.timing
    );
    assert!(
        (passes + get("other") - get("total")).abs() < 5e-3,
        "{}",
        s.timing
    );
    assert!(get("sinks") > 0.0 && get("integrate") > 0.0, "{}", s.timing);
    eprintln!(
        "Phantom's sink: {:.6e} -> {:.6e} Msun in 10 steps (t {:.1} -> {:.1})",
        start.sinks[0].mass, end.sinks[0].mass, start.time, end.time
    );
}

/// The rotating lab cloud (ω = 1.35e-13 s⁻¹, barotropic, N ≈ 2 500): total angular momentum
/// (orbital + sink spin, the `.ev` angtot) is conserved through sink formation and accretion.
#[test]
fn rotating_collapse_conserves_angular_momentum_through_sink_formation() {
    let dir = common::scratch("rot");
    let inp = common::setup_scene(
        &dir,
        "r2sphere",
        "rot",
        &[
            ("n_particles", "2500"),
            ("angvel", "1.35e-13"),
            ("eos", "\"barotropic\""),
            ("tmax_tff", "0.06"),
            ("dtmax_tff", "0.03"),
        ],
    );
    sph::simulation::run(&inp, &common::quiet()).unwrap();
    let ev = sph::io::ev::read(&dir.join("rot01.ev")).unwrap();
    let col = ev.labels.iter().position(|l| l == "angtot").unwrap();
    let l0 = ev.rows[0][col];
    let worst = ev
        .rows
        .iter()
        .map(|r| (r[col] / l0 - 1.0).abs())
        .fold(0.0, f64::max);
    let rows = sph::io::sinkfile::read(&dir.join("rot01.sink")).unwrap();
    eprintln!(
        "angular momentum: worst relative change {worst:.2e} over {} .ev lines; sink formed at t = {:.1}",
        ev.rows.len(),
        rows.first().map(|r| r.1[0]).unwrap_or(f64::NAN)
    );
    assert!(!rows.is_empty(), "no sink formed");
    assert!(worst <= 1e-3, "angular momentum changed by {worst}");
}
