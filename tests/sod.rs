//! Sod shock tube at t = 0.2 against the exact Riemann solution (L1 norms over −0.4 < x < 0.4,
//! volume-weighted, as the Phantom reference measures them); results independent of threads.

mod common;
use sph::exact::riemann::{Riemann, l1_errors};
use sph::io::snapshot::read_state;
use sph::simulation::run;

fn exact() -> Riemann {
    Riemann::sod(5.0 / 3.0)
}

#[test]
fn sod_nx64_l1_norms() {
    let dir = common::scratch("sod64");
    let inp = common::setup_scene(&dir, "sod", "sod", &[("nx", "64"), ("dtmax", "0.1")]);
    let s = run(&inp, &common::quiet()).unwrap();
    let st = read_state(s.dumps.last().unwrap()).unwrap();
    assert!((st.time - 0.2).abs() < 1e-12);
    let e = l1_errors(&st, &exact(), -0.4, 0.4);
    eprintln!(
        "Sod nx=64: L1 rho {:.4e} vx {:.4e} P {:.4e} ({} steps, {:.1} s)",
        e[0], e[1], e[2], s.steps, s.wall
    );
    // Phantom (quintic, h_fact 1.0): 1.10e-2, 2.35e-2, 8.84e-3
    assert!(e[0] <= 1.2e-2, "L1(rho) = {}", e[0]);
    assert!(e[1] <= 2.5e-2, "L1(vx) = {}", e[1]);
    assert!(e[2] <= 1.0e-2, "L1(P) = {}", e[2]);
    // energy: the walls are fixed and the waves have not reached them by t = 0.2, so no work
    // is done on the gas and E_kin + E_therm is conserved (mass is, trivially: equal masses)
    let st0 = read_state(&s.dumps[0]).unwrap();
    let e0 = sph::energies::totals(&st0);
    let e1 = sph::energies::totals(&st);
    let (t0, t1) = (e0.ekin + e0.etherm, e1.ekin + e1.etherm);
    eprintln!("Sod nx=64: E {t0:.8e} -> {t1:.8e} ({:.2e})", (t1 - t0) / t0);
    assert!(((t1 - t0) / t0).abs() < 1e-4, "energy {t0} -> {t1}");
}

#[test]
fn results_identical_with_one_and_two_threads() {
    let over = [
        ("nx", "16"),
        ("ny", "16"),
        ("tmax", "0.05"),
        ("dtmax", "0.05"),
    ];
    common::assert_thread_independent("sod", "t", &over);
}
