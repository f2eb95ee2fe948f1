//! The turbulent cluster run end to end at a CI size (issue 17 item 6): the `cluster` scene
//! at ≈ 4 000 particles (its defaults otherwise: 50 Msun, 0.1875 pc, isothermal, Mach 6.3
//! turbulence, seed 42) to 1.5 t_ff with the global step forms at least two sinks, with the
//! same dumps, `.ev` and `.sink` files on 1 and 2 threads, and conserves mass exactly and
//! momentum and angular momentum through every sink creation and accretion.

mod common;
use sph::io::snapshot::read_state;

#[test]
fn small_cluster_forms_sinks_conserving_mass_momentum_and_angular_momentum() {
    let over = [("n_particles", "4000")];
    common::assert_thread_independent("cluster", "cl", &over);
    let dir = |t: usize| {
        std::env::temp_dir().join(format!(
            "sph-test-cluster-threads{t}-{}",
            std::process::id()
        ))
    };
    let sink = |t: usize| std::fs::read_to_string(dir(t).join("cl01.sink")).unwrap();
    assert_eq!(sink(1), sink(2), ".sink differs between 1 and 2 threads");
    let d = dir(2);

    // the sinks: at least two, each formed once, their mass the particles they took
    let rows = sph::io::sinkfile::read(&d.join("cl01.sink")).unwrap();
    let nsinks = rows.iter().map(|r| r.0).max().map_or(0, |k| k + 1);
    assert!(nsinks >= 2, "{nsinks} sink(s) by 1.5 t_ff");
    let first = read_state(&d.join("cl_00000")).unwrap();
    let mut last_k = 0;
    while d.join(format!("cl_{:05}", last_k + 1)).exists() {
        last_k += 1;
    }
    let last = read_state(&d.join(format!("cl_{last_k:05}"))).unwrap();
    let (m0, m1) = (common::total_mass(&first), common::total_mass(&last));
    // (to the round-off of summing N masses: N ε)
    let tol = first.parts.len() as f64 * f64::EPSILON;
    assert!(((m1 - m0) / m0).abs() <= tol, "total mass {m0} -> {m1}");
    let accreted = last.parts.h.iter().filter(|&&h| h < 0.0).count() as f64;
    let in_sinks: f64 = last.sinks.iter().map(|s| s.mass).sum();
    assert!(
        (in_sinks - accreted * last.parts.massoftype[0]).abs() <= 1e-12 * in_sinks,
        "sinks hold {in_sinks}, accreted particles {}",
        accreted * last.parts.massoftype[0]
    );

    // momentum and angular momentum on every .ev line, creation and accretion included: the
    // total momentum against the momentum scale Σ m|v| (the turbulence's), the angular momentum
    // (orbital plus the sinks' spin) against its start
    let ev = sph::io::ev::read(&d.join("cl01.ev")).unwrap();
    let (mom, ang) = (ev.column("totmom").unwrap(), ev.column("angtot").unwrap());
    let p = &first.parts;
    let scale: f64 = (0..p.len()).map(|i| p.mass(i) * p.vel[i].norm()).sum();
    let worst_p = mom.iter().fold(0.0f64, |a, &x| a.max(x)) / scale;
    let worst_l = ang
        .iter()
        .map(|l| (l / ang[0] - 1.0).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "cluster 4000: {nsinks} sinks, {:.3} Msun in them at t = {:.4e}; |P|/Σm|v| ≤ {worst_p:.1e}, |ΔL/L| ≤ {worst_l:.1e} over {} .ev lines",
        in_sinks * last.units.umass / sph::units::SOLARM,
        last.time,
        mom.len()
    );
    assert!(
        worst_p <= 1e-12,
        "momentum drifted to {worst_p:e} of Σ m|v|"
    );
    // (the tree's far field is not central: 1.5e-5 measured over the run)
    assert!(worst_l <= 1e-4, "angular momentum changed by {worst_l:e}");
}
