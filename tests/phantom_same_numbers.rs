//! One derivative pass (nmax = 0) from Phantom's own t = 0 r2sphere dump with its own `.in`:
//! our density and potential against the values Phantom stored in the dump it wrote at t = 0.
//!
//! The per-particle potential Phantom stored differs from direct summation over the same
//! particles by 5% (median), while its total E_grav agrees with direct summation to 2e-4; so the
//! per-particle potential is checked against direct summation (ours agrees to 2.8e-6 in the
//! median; asserted to 1e-5) and the total against Phantom's.

mod common;
use sph::io::snapshot::read_state;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn density_and_potential_match_phantom() {
    let Some(r) = common::reference_dir() else {
        return;
    };
    let dir = common::scratch("phantom-t0");
    // start our h–ρ solve 30% away from Phantom's h, so that matching its density is earned
    let mut start = read_state(&r.join("r2sphere_n30k_dump00000_t0")).unwrap();
    start.parts.h.iter_mut().for_each(|h| *h *= 1.3);
    let hp = sph::params::Params::default().header_params();
    let d = sph::io::snapshot::to_dump(
        &start,
        &hp,
        true,
        "FT:Phantom:test (hydro+grav): 01/01/2026 00:00:00.0",
    );
    std::fs::write(dir.join("r2sphere_00000"), d.to_bytes()).unwrap();
    let text = std::fs::read_to_string(r.join("r2sphere_n30k_generated.in"))
        .unwrap()
        .replace("r2sphere_00000.tmp", "r2sphere_00000")
        .replace("nmax =          -1", "nmax =           0");
    let inp = dir.join("r2sphere.in");
    std::fs::write(&inp, text).unwrap();
    let theirs = read_state(&r.join("r2sphere_n30k_dump00000_t0")).unwrap();
    let s = sph::simulation::run(&inp, &common::quiet()).unwrap();
    assert_eq!(s.steps, 0);
    let ours = read_state(s.dumps.last().unwrap()).unwrap();
    assert_eq!(ours.parts.len(), theirs.parts.len());
    // match particles by their original index
    let mut by_id = vec![0usize; theirs.parts.len()];
    for (i, &id) in theirs.parts.iorig.iter().enumerate() {
        by_id[(id - 1) as usize] = i;
    }
    let (mut drho, mut dpot) = (Vec::new(), Vec::new());
    for i in 0..ours.parts.len() {
        let j = by_id[(ours.parts.iorig[i] - 1) as usize];
        let (r1, r2) = (ours.rho_from_h(i), theirs.rho_from_h(j));
        drho.push((r1 / r2 - 1.0).abs());
        let (p1, p2) = (ours.derived.poten[i], theirs.derived.poten[j]);
        dpot.push((p1 / p2 - 1.0).abs());
    }
    let (mr, mp) = (median(drho), median(dpot));
    let e1: f64 = ours.derived.poten.iter().sum();
    let e2: f64 = theirs.derived.poten.iter().sum();
    let (_, phi) = sph::gravity::direct::direct(&ours.parts, 1.0);
    let dd: Vec<f64> = (0..ours.parts.len())
        .map(|i| (ours.derived.poten[i] / (0.5 * ours.parts.mass(i) * phi[i]) - 1.0).abs())
        .collect();
    let md = median(dd);
    eprintln!(
        "vs Phantom: median |drho/rho| {mr:.2e}, median |dpot/pot| {mp:.2e} (Phantom's stored values), \
         vs direct summation {md:.2e}; E_grav {e1:.6e} vs Phantom {e2:.6e}"
    );
    assert!(mr <= 1e-5, "density: median relative difference {mr}");
    assert!(
        md <= 1e-5,
        "potential vs direct summation: median relative difference {md}"
    );
    assert!((e1 / e2 - 1.0).abs() <= 1e-3, "E_grav {e1} vs Phantom {e2}");
}

/// The first steps of Phantom's own global-timestep r2sphere run (same dump, same .in): the
/// times of the `.ev` lines (set by the timestep criteria) and the maximum density agree.
#[test]
fn first_steps_follow_phantoms_global_timestep_run() {
    let Some(r) = common::reference_dir() else {
        return;
    };
    let dir = common::scratch("phantom-gts");
    std::fs::copy(
        r.join("r2sphere_n30k_dump00000_t0"),
        dir.join("r2sphere_00000"),
    )
    .unwrap();
    let text = std::fs::read_to_string(r.join("r2sphere_n30k_generated.in"))
        .unwrap()
        .replace("r2sphere_00000.tmp", "r2sphere_00000")
        .replace("nmax =          -1", "nmax =           8");
    let inp = dir.join("r2sphere.in");
    std::fs::write(&inp, text).unwrap();
    sph::simulation::run(&inp, &common::quiet()).unwrap();
    let ours = sph::io::ev::read(&dir.join("r2sphere01.ev")).unwrap();
    let theirs = sph::io::ev::read(&r.join("r2sphere_gts_n30k.ev")).unwrap();
    let col =
        |t: &sph::io::ev::EvTable, name: &str| t.labels.iter().position(|l| l == name).unwrap();
    for k in 1..=4 {
        let (a, b) = (&ours.rows[k], &theirs.rows[k]);
        let dt = a[col(&ours, "time")] / b[col(&theirs, "time")] - 1.0;
        let dr = a[col(&ours, "rho max")] / b[col(&theirs, "rho max")] - 1.0;
        eprintln!(
            "ev line {k}: time {:+.2e}, rho max {:+.2e} relative to Phantom",
            dt, dr
        );
        assert!(
            dt.abs() < 1e-3 && dr.abs() < 1e-3,
            "line {k}: time {dt}, rho max {dr}"
        );
    }
}

/// `sph setup r2sphere` with the reference's keys puts its particles where Phantom's setup put
/// them: the same count (30 000 asked, 32 799 placed) and, matched by position, each of ours
/// within a small fraction of the spacing of one of Phantom's.
#[test]
fn r2sphere_setup_places_particles_as_phantom() {
    let Some(r) = common::reference_dir() else {
        return;
    };
    let dir = common::scratch("phantom-placement");
    let inp = common::setup_scene(
        &dir,
        "r2sphere",
        "p",
        &[("n_particles", "30000"), ("eos", "\"barotropic\"")],
    );
    let ours = read_state(&inp.with_file_name("p_00000.tmp")).unwrap();
    let theirs = read_state(&r.join("r2sphere_n30k_dump00000_t0")).unwrap();
    assert_eq!(ours.parts.len(), theirs.parts.len());
    // nearest of Phantom's particles to each of ours, by a sort on x and a window
    let mut t: Vec<_> = theirs.parts.pos.clone();
    t.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let mut worst = 0.0f64;
    for (i, p) in ours.parts.pos.iter().enumerate() {
        let h = ours.parts.h[i];
        let lo = t.partition_point(|q| q[0] < p[0] - 0.01 * h);
        let hi = t.partition_point(|q| q[0] <= p[0] + 0.01 * h);
        let d = t[lo..hi]
            .iter()
            .map(|q| (q - p).norm())
            .fold(f64::INFINITY, f64::min);
        worst = worst.max(d / h);
    }
    assert!(
        worst < 2e-4,
        "a particle is {worst:.2e} h from Phantom's nearest"
    );
}
