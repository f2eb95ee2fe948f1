//! Sedov–Taylor blast at t = 0.1: shock radius against R = ξ₀ (E t²/ρ₀)^{1/5}, total energy and
//! linear momentum conserved.

mod common;
use sph::energies::totals;
use sph::exact::sedov;
use sph::io::snapshot::read_state;
use sph::simulation::run;

#[test]
fn sedov_radius_and_conservation() {
    let dir = common::scratch("sedov");
    let inp = common::setup_scene(&dir, "sedov", "blast", &[("nx", "32"), ("dtmax", "0.05")]);
    let s = run(&inp, &common::quiet()).unwrap();
    let st = read_state(s.dumps.last().unwrap()).unwrap();
    let st0 = read_state(&s.dumps[0]).unwrap();
    let (t0, t1) = (totals(&st0), totals(&st));
    let de = (t1.etot - t0.etot) / t0.etot;
    let p = &st.parts;
    let sum_mv: f64 = (0..p.len()).map(|i| p.mass(i) * p.vel[i].norm()).sum();
    let rs = common::shock_radius(&st);
    let rst = sedov::radius(1.0, 1.0, st.time, 5.0 / 3.0);
    eprintln!(
        "Sedov nx=32: R = {rs:.4} vs {rst:.4} ({:+.2}%), dE/E = {de:.3e}, |P|/sum m|v| = {:.3e}, {} steps {:.1} s",
        100.0 * (rs / rst - 1.0),
        t1.totmom() / sum_mv,
        s.steps,
        s.wall
    );
    assert!((rs / rst - 1.0).abs() < 0.02, "shock radius {rs} vs {rst}");
    assert!(t1.totmom() <= 1e-12 * sum_mv, "momentum {}", t1.totmom());
    assert!(de.abs() <= 5e-4, "energy error {de}");
}
