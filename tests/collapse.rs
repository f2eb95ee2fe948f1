//! Collapse problems with self-gravity: the pressure-free collapse of a uniform sphere against
//! the free-fall time, and the Evrard collapse's energy conservation and bounce.

mod common;
use sph::boundary::Domain;
use sph::eos::Eos;
use sph::params::Params;
use sph::particles::{IGAS, Particles, V3};
use sph::physics::Physics;
use sph::setup::sphere::lattice_ball;
use sph::state::State;
use sph::step::Engine;
use sph::units::Units;

/// Radius enclosing the given mass fraction.
fn lagrangian_radius(st: &State, frac: f64) -> f64 {
    let mut r: Vec<f64> = st.parts.pos.iter().map(|x| x.norm()).collect();
    r.sort_by(f64::total_cmp);
    r[((r.len() as f64 * frac) as usize).min(r.len() - 1)]
}

/// A cold uniform ball of `n` lattice particles (mass 1, radius 1, G = 1), isothermal with
/// c_s² = `cs2`, self-gravitating, with its first derivatives: (state, .in, physics, engine).
fn cold_ball(n: usize, cs2: f64) -> (State, Params, Physics, Engine) {
    let pts = lattice_ball(n);
    let mut p = Particles::default();
    p.massoftype[0] = 1.0 / pts.len() as f64;
    let rho0 = 3.0 / (4.0 * std::f64::consts::PI);
    let h = 1.2 * (p.massoftype[0] / rho0).cbrt();
    for x in &pts {
        p.push(*x, V3::zeros(), h, IGAS);
    }
    let mut st = State::new(
        p,
        Domain::open(),
        Units::with_g_one(1.0, 1.0),
        Eos::Isothermal { cs2 },
        1.2,
    );
    st.gravity = true;
    let prm = Params {
        ieos: 1,
        ..Params::default()
    };
    let ph = Physics::decide(&st, &prm).unwrap();
    let mut eng = Engine::default();
    eng.rebuild(&mut st);
    eng.initial_derivs(&mut st, &prm, &ph).unwrap();
    (st, prm, ph, eng)
}

#[test]
fn cold_uniform_sphere_collapses_at_the_free_fall_time() {
    // c_s² = 1e-6: the sound-crossing time is 10³ free-fall times, so pressure is negligible
    let (mut st, prm, ph, mut eng) = cold_ball(4000, 1e-6);
    let rho0 = 3.0 / (4.0 * std::f64::consts::PI);
    let tff = (3.0 * std::f64::consts::PI / (32.0 * rho0)).sqrt();
    let r0 = lagrangian_radius(&st, 0.5);
    // a shell's radius falls to 10% of its start at t = (β + sinβ cosβ)(2/π) t_ff, cos²β = 0.1
    let beta = 0.1f64.sqrt().acos();
    let t10 = (beta + beta.sin() * beta.cos()) * 2.0 / std::f64::consts::PI * tff;
    let mut t_hit = None;
    let mut steps = 0;
    while st.time < 1.2 * tff && steps < 5000 {
        let (dt, _, _) = eng.timestep(&st, &prm);
        eng.step(&mut st, &prm, &ph, dt).unwrap();
        steps += 1;
        if lagrangian_radius(&st, 0.5) < 0.1 * r0 {
            t_hit = Some(st.time);
            break;
        }
    }
    let t = t_hit.expect("the half-mass radius never fell to 10%");
    eprintln!(
        "cold collapse: r_50 at 10% after t = {t:.4} vs {t10:.4} ({:+.2}%), t_ff = {tff:.4}, {steps} steps",
        100.0 * (t / t10 - 1.0)
    );
    assert!(
        (t / t10 - 1.0).abs() < 0.03,
        "collapse at {t}, expected {t10}"
    );
}

#[test]
fn evrard_conserves_energy_and_bounces_near_t1() {
    let dir = common::scratch("evrard");
    let inp = common::setup_scene(
        &dir,
        "evrard",
        "ev",
        &[("n_particles", "3000"), ("dtmax", "0.1")],
    );
    run_and_check(&inp, &dir);
}

fn run_and_check(inp: &std::path::Path, dir: &std::path::Path) {
    let s = sph::simulation::run(inp, &common::quiet()).unwrap();
    let ev = sph::io::ev::read(&dir.join("ev01.ev")).unwrap();
    let col = |name: &str| ev.labels.iter().position(|l| l == name).unwrap();
    let (ct, ce, cp) = (col("time"), col("etot"), col("epot"));
    let e0 = ev.rows[0][ce];
    let mut worst: f64 = 0.0;
    let (mut tmin, mut pmin) = (0.0, f64::INFINITY);
    for r in &ev.rows {
        worst = worst.max(((r[ce] - e0) / e0).abs());
        if r[cp] < pmin {
            pmin = r[cp];
            tmin = r[ct];
        }
    }
    eprintln!(
        "Evrard: |dE/E| max {worst:.3e} to t = {:.2}, deepest potential at t = {tmin:.3}, {} steps, {:.1} s",
        s.final_time, s.steps, s.wall
    );
    assert!((s.final_time - 3.0).abs() < 1e-9);
    assert!(worst < 0.01, "energy drift {worst}");
    assert!(
        (0.8..=1.3).contains(&tmin),
        "maximum compression at t = {tmin}"
    );
}

#[test]
fn selfgravity_key_overrides_the_dump() {
    let dir = common::scratch("gravkey");
    let inp = common::setup_scene(
        &dir,
        "evrard",
        "g",
        &[("n_particles", "500"), ("tmax", "0.01"), ("dtmax", "0.01")],
    );
    let text = std::fs::read_to_string(&inp).unwrap();
    std::fs::write(
        &inp,
        text.replace(
            "              C_cour =",
            "         selfgravity =           F    ! off\n              C_cour =",
        ),
    )
    .unwrap();
    let s = sph::simulation::run(&inp, &common::quiet()).unwrap();
    let st = sph::io::snapshot::read_dump(s.dumps.last().unwrap()).unwrap();
    assert!(!st.fileid.contains("+grav"), "{}", st.fileid);
    assert!(st.blocks[0].get("poten").is_none());
}

#[test]
fn gravity_runs_identical_with_one_and_two_threads() {
    let over = [("n_particles", "2000"), ("tmax", "0.05"), ("dtmax", "0.05")];
    common::assert_thread_independent("evrard", "g", &over);
}

/// A particle's `poten` is its own (review item 1): after some particles are accreted and the
/// tree reorders the rest, the accreted ones hold 0 — not the softening correction that another
/// particle left at their index in the force pass's output — and every live particle's
/// potential is unchanged by the reordering.
#[test]
fn accreted_particles_hold_no_other_particles_potential() {
    let (mut st, prm, ph, mut eng) = cold_ball(2000, 1e-3);
    // accrete every seventh particle (by original index), then move everything so that the
    // rebuilt tree orders the particles differently
    for i in 0..st.parts.len() {
        if st.parts.iorig[i] % 7 == 0 {
            st.parts.h[i] = -st.parts.h[i].abs();
        }
    }
    for x in st.parts.pos.iter_mut() {
        *x = V3::new(x[1], x[2], x[0]) * 0.999;
    }
    eng.rebuild(&mut st);
    eng.derivs(&mut st, &prm, &ph).unwrap();
    let d = &st.derived;
    let mut live_before = vec![0.0; st.parts.len()];
    let mut accreted = 0;
    for i in 0..st.parts.len() {
        if st.parts.h[i] <= 0.0 {
            assert_eq!(d.poten[i], 0.0, "accreted particle {i} holds a potential");
            accreted += 1;
        } else {
            assert!(d.poten[i] < 0.0);
            live_before[st.parts.iorig[i] as usize - 1] = d.poten[i];
        }
    }
    assert!(accreted > 250, "{accreted}");
    // the same positions again, in another order: each live particle's own potential
    for x in st.parts.pos.iter_mut() {
        *x += V3::new(1e-12, 0.0, 0.0);
    }
    eng.rebuild(&mut st);
    eng.derivs(&mut st, &prm, &ph).unwrap();
    for i in 0..st.parts.len() {
        if st.parts.h[i] > 0.0 {
            let before = live_before[st.parts.iorig[i] as usize - 1];
            assert!(
                (st.derived.poten[i] - before).abs() < 1e-6 * before.abs(),
                "particle {}: {} against {before}",
                st.parts.iorig[i],
                st.derived.poten[i]
            );
        }
    }
}
