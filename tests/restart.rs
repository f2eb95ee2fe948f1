//! `sph run` continues from the full dump named in the rewritten `.in`, and runs from Phantom's
//! own dumps with Phantom's own `.in`.

mod common;
use sph::io::snapshot::read_state;
use sph::simulation::run;

fn set_tmax(inp: &std::path::Path, tmax: &str) {
    let text: String = std::fs::read_to_string(inp)
        .unwrap()
        .lines()
        .map(|l| {
            if l.trim_start().starts_with("tmax =") {
                format!("                tmax =  {tmax:>10}    ! end time")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(inp, text).unwrap();
}

#[test]
fn restart_continues_from_last_full_dump() {
    let over = [
        ("nx", "16"),
        ("ny", "16"),
        ("tmax", "0.02"),
        ("dtmax", "0.01"),
    ];
    // interrupted: run to 0.02, then on to 0.04 from the rewritten .in
    let dir = common::scratch("restart-a");
    let inp = common::setup_scene(&dir, "sod", "r", &over);
    let first = run(&inp, &common::quiet()).unwrap();
    assert_eq!(first.dumps.len(), 3); // r_00000 at t = 0, r_00001, r_00002
    let prm = sph::params::Params::read(&inp).unwrap();
    assert_eq!(prm.dumpfile, "r_00002");
    assert_eq!(prm.logfile, "r02.log");
    // a restart point of a run with the switch carries the last force pass's accelerations
    // (the ∇·a of its next step, so that a restart needs one derivative pass, not Phantom's
    // two of a fresh start); the setup's dump, before any force pass, does not
    let d = sph::io::snapshot::read_dump(first.dumps.last().unwrap()).unwrap();
    for t in sph::io::snapshot::ACC_TAGS {
        assert!(d.blocks[0].get(t).is_some(), "array {t} missing");
    }
    let st = read_state(first.dumps.last().unwrap()).unwrap();
    assert_eq!(st.derived.acc.len(), st.parts.len());
    assert!(st.derived.acc.iter().any(|a| a.norm() > 1e-3));
    assert!(
        read_state(&dir.join("r_00000.tmp"))
            .unwrap()
            .derived
            .acc
            .is_empty()
    );
    set_tmax(&inp, "0.040");
    let second = run(&inp, &common::quiet()).unwrap();
    let names: Vec<String> = second
        .dumps
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().to_string())
        .collect();
    assert_eq!(names, ["r_00003", "r_00004"]);
    assert!(dir.join("r02.ev").exists());
    let a = read_state(second.dumps.last().unwrap()).unwrap();
    // uninterrupted run to 0.04
    let dir = common::scratch("restart-b");
    let inp = common::setup_scene(
        &dir,
        "sod",
        "r",
        &[
            ("nx", "16"),
            ("ny", "16"),
            ("tmax", "0.04"),
            ("dtmax", "0.01"),
        ],
    );
    let whole = run(&inp, &common::quiet()).unwrap();
    let b = read_state(whole.dumps.last().unwrap()).unwrap();
    assert_eq!(a.time, b.time);
    // every full dump is a restart point: the run goes on from what the dump holds (h and α in
    // single precision, the switch's history cleared) exactly as a restart does, so the
    // continuation is bit-identical to the uninterrupted run
    assert_eq!(a.parts.iorig, b.parts.iorig);
    assert_eq!(a.parts.pos, b.parts.pos);
    assert_eq!(a.parts.vel, b.parts.vel);
    assert_eq!(a.parts.u, b.parts.u);
    assert_eq!(a.parts.h, b.parts.h);
    assert_eq!(a.parts.alpha, b.parts.alpha);
}

#[test]
fn runs_from_phantoms_sod_dump_and_in() {
    let Some(r) = common::reference_dir() else {
        return;
    };
    let dir = common::scratch("phantom-sod");
    std::fs::copy(r.join("sod_nx64_dump_t0.2"), dir.join("shock_00004")).unwrap();
    let inp = dir.join("shock.in");
    std::fs::copy(r.join("sod_nx64.in"), &inp).unwrap();
    // a few steps past Phantom's t = 0.2, with its quintic kernel
    set_tmax(&inp, "0.205");
    let mut text = std::fs::read_to_string(&inp).unwrap();
    text = text.replace(
        "               hfact =",
        "              kernel = quintic\n               hfact =",
    );
    std::fs::write(&inp, text).unwrap();
    let s = run(&inp, &common::quiet()).unwrap();
    assert!(s.steps > 0);
    let st = read_state(s.dumps.last().unwrap()).unwrap();
    assert!((st.time - 0.205).abs() < 1e-12);
    assert_eq!(st.parts.len(), 41472);
    assert_eq!(st.parts.count_of_type(3), 4320);
    // the flow is still Sod's: the shock has moved on at about 1.75 × t
    let ex = sph::exact::riemann::Riemann::sod(5.0 / 3.0);
    let e = sph::exact::riemann::l1_errors(&st, &ex, -0.4, 0.4);
    assert!(e[0] < 1.5e-2, "L1(rho) = {}", e[0]);
}

#[test]
fn ev_columns_match_phantoms_for_the_same_physics() {
    let Some(r) = common::reference_dir() else {
        return;
    };
    let theirs = sph::io::ev::read(&r.join("sod_nx64.ev")).unwrap();
    let dir = common::scratch("evcols");
    let inp = common::setup_scene(
        &dir,
        "sod",
        "e",
        &[
            ("nx", "8"),
            ("ny", "16"),
            ("tmax", "0.01"),
            ("dtmax", "0.01"),
        ],
    );
    run(&inp, &common::quiet()).unwrap();
    let ours = sph::io::ev::read(&dir.join("e01.ev")).unwrap();
    assert_eq!(ours.labels, theirs.labels);
    // the header line is byte-identical too
    let first = |p: &std::path::Path| {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .next()
            .unwrap()
            .to_string()
    };
    assert_eq!(first(&dir.join("e01.ev")), first(&r.join("sod_nx64.ev")));
}
