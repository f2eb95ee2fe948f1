//! What the `.in` keys that control a run do (review issue 15, item 4): the corrector's
//! iterations on `tolv`, `nmaxdumps`, and the refusal of keys sph would otherwise ignore.

mod common;
use sph::simulation::run;
use std::path::Path;

/// Set `key = value` in a `.in` (the key must be there already, or is appended).
fn set_key(inp: &Path, key: &str, value: &str) {
    let text = std::fs::read_to_string(inp).unwrap();
    let mut found = false;
    let mut out: Vec<String> = text
        .lines()
        .map(|l| {
            if l.split('=').next().map(str::trim) == Some(key) {
                found = true;
                format!("{key} = {value}")
            } else {
                l.to_string()
            }
        })
        .collect();
    if !found {
        out.push(format!("{key} = {value}"));
    }
    std::fs::write(inp, out.join("\n") + "\n").unwrap();
}

fn sod(name: &str) -> std::path::PathBuf {
    let dir = common::scratch(name);
    common::setup_scene(
        &dir,
        "sod",
        "sod",
        &[
            ("nx", "16"),
            ("ny", "16"),
            ("tmax", "0.05"),
            ("dtmax", "0.01"),
        ],
    )
}

/// Phantom's corrector: with a tolerance far below the velocity-dependent (viscous) part of
/// the force the step is iterated, and the answer stays that of the default tolerance; with
/// `tolv` ≥ 100 it never is; with a tolerance no iteration can meet the iterations stop once
/// the error no longer falls, and the step limit the error sets stops the run at the dt floor.
#[test]
fn tolv_iterates_the_corrector_and_stops_when_it_cannot_converge() {
    let base = sod("tolv-base");
    let s0 = run(&base, &common::quiet()).unwrap();
    let tight = sod("tolv-tight");
    set_key(&tight, "tolv", "1e-9");
    let s1 = run(&tight, &common::quiet()).unwrap();
    assert!(
        s1.tolv_iterations > s0.tolv_iterations,
        "tolv 1e-9: {} iterations, default: {}",
        s1.tolv_iterations,
        s0.tolv_iterations
    );
    let off = sod("tolv-off");
    set_key(&off, "tolv", "1e3");
    let s2 = run(&off, &common::quiet()).unwrap();
    assert_eq!(s2.tolv_iterations, 0);
    let a = sph::io::snapshot::read_state(s0.dumps.last().unwrap()).unwrap();
    let b = sph::io::snapshot::read_state(s1.dumps.last().unwrap()).unwrap();
    let l1 = |st: &sph::state::State| {
        sph::exact::riemann::l1_errors(st, &sph::exact::riemann::Riemann::sod(5.0 / 3.0), -0.4, 0.4)
    };
    let (ea, eb) = (l1(&a), l1(&b));
    for k in 0..3 {
        assert!(
            (ea[k] - eb[k]).abs() < 0.05 * ea[k],
            "L1 with tolv 1e-9 {eb:?} against the default's {ea:?}"
        );
    }
    // a tolerance no iteration can meet: the iterations stop once the error no longer falls,
    // and the tolv criterion then shrinks the step until the dt floor stops the run with a
    // one-line diagnosis naming it
    let never = sod("tolv-never");
    set_key(&never, "tolv", "1e-300");
    let e = run(&never, &common::quiet()).unwrap_err().to_string();
    assert!(
        e.contains("fell below dtmin") && e.contains("tolv criterion") && !e.contains('\n'),
        "{e}"
    );
}

/// `nmaxdumps` stops the run after that many full dumps, which a rerun continues from.
#[test]
fn nmaxdumps_stops_after_that_many_full_dumps() {
    let inp = sod("nmaxdumps");
    set_key(&inp, "nfulldump", "1");
    set_key(&inp, "nmaxdumps", "2");
    let s = run(&inp, &common::quiet()).unwrap();
    // the setup's dump (number 0) and two more
    assert_eq!(s.dumps.len(), 3, "{:?}", s.dumps);
    assert!(
        (s.final_time - 0.02).abs() < 1e-9,
        "stopped at {}",
        s.final_time
    );
    let s2 = run(&inp, &common::quiet()).unwrap();
    assert!((s2.final_time - 0.04).abs() < 1e-9, "{}", s2.final_time);
}

/// Keys Phantom has whose other values sph would silently ignore are refused, naming the
/// line; at their harmless values they are read (as every Phantom `.in` carries them).
#[test]
fn keys_sph_cannot_honour_are_refused_with_their_line() {
    for (key, value) in [
        ("r_merge_cond", "0.1"),
        ("r_merge_uncond", "1e-3"),
        ("isink_potential", "1"),
        ("track_lum", "T"),
        ("gw", "T"),
        ("Tfloor", "10."),
        ("dtmax_dratio", "1.258"),
    ] {
        let inp = sod(&format!("refuse-{key}"));
        set_key(&inp, key, value);
        let e = run(&inp, &common::quiet()).unwrap_err().to_string();
        let line = std::fs::read_to_string(&inp)
            .unwrap()
            .lines()
            .position(|l| l.starts_with(&format!("{key} =")))
            .unwrap()
            + 1;
        assert!(
            e.contains(&format!("sod.in:{line}:"))
                && e.contains(key)
                && e.contains("not supported"),
            "{key} = {value}: {e}"
        );
    }
    for (key, value) in [
        ("r_merge_cond", "0."),
        ("Tfloor", "0."),
        ("dtwallmax", "024:00"),
    ] {
        let inp = sod(&format!("accept-{key}"));
        set_key(&inp, key, value);
        set_key(&inp, "nmax", "0");
        run(&inp, &common::quiet()).unwrap();
    }
}

/// `avdecayconst` (older Phantom `.in` files) is honoured: a faster decay leaves less
/// viscosity behind the shock.
#[test]
fn avdecayconst_sets_the_decay_of_the_switch() {
    let mean_alpha = |name: &str, c: &str| {
        let inp = sod(name);
        set_key(&inp, "avdecayconst", c);
        let s = run(&inp, &common::quiet()).unwrap();
        let st = sph::io::snapshot::read_state(s.dumps.last().unwrap()).unwrap();
        st.parts.alpha.iter().sum::<f64>() / st.parts.len() as f64
    };
    let (slow, fast) = (
        mean_alpha("avdecay-slow", "0.05"),
        mean_alpha("avdecay-fast", "0.5"),
    );
    assert!(
        fast < 0.95 * slow,
        "mean alpha {fast} (0.5) against {slow} (0.05)"
    );
}

/// A Phantom user's `.in` switched from ieos = 1 to 8 without the threshold keys runs on
/// Phantom's defaults (rhocrit0 = 1e-18 among them): with no warm medium in the dump
/// (polyk2 = 0) rhocrit0 is dropped, as Phantom does; with one, P/ρ = polyk2 below
/// rhocrit0 (1 − drhocrit).
#[test]
fn ieos_8_without_threshold_keys_runs_on_phantoms_defaults() {
    let dir = common::scratch("ieos8-defaults");
    let inp = common::setup_scene(&dir, "r2sphere", "iso", &[("n_particles", "800")]);
    let text = std::fs::read_to_string(&inp).unwrap();
    assert!(
        !text.contains("rhocrit0"),
        "the isothermal .in has no thresholds"
    );
    set_key(&inp, "ieos", "8");
    set_key(&inp, "nmax", "2");
    let s = run(&inp, &common::quiet()).unwrap();
    assert_eq!(s.steps, 2);
    let prm = sph::params::Params::read(&inp).unwrap();
    assert_eq!(prm.rhocrit0, 1e-18);
    let mut st = sph::io::snapshot::read_state(&dir.join(&prm.dumpfile)).unwrap();
    assert!(sph::eos::warm_medium_note(&st, &prm).is_some());
    let eos = sph::eos::eos_from_params(&st, &prm, 1.0).unwrap();
    let sph::eos::Eos::Barotropic(b) = eos else {
        panic!("not barotropic")
    };
    assert!(b.warm.is_none());
    // a warm medium in the header: used below rhocrit0 (code units)
    st.polyk2 = 30.0 * st.eos.polyk();
    let sph::eos::Eos::Barotropic(b) = sph::eos::eos_from_params(&st, &prm, 1.0).unwrap() else {
        panic!("not barotropic")
    };
    let ud = st.units.unit_density();
    let w = b.warm.as_ref().unwrap();
    assert!((w.rho0 - 1e-18 / ud).abs() < 1e-9 * w.rho0);
    assert_eq!(b.ponrho_gamma(0.1 * w.rho_t).0, st.polyk2);
    assert_eq!(b.ponrho_gamma(2.0 * w.rho0).0, st.eos.polyk());
}

/// A value that is wrong only because the key is absent (a default) names the file and says
/// so, never a line 0.
#[test]
fn errors_about_absent_keys_name_no_line() {
    let inp = sod("absent-key");
    let text = std::fs::read_to_string(&inp).unwrap();
    let text: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("dtmax"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&inp, text).unwrap();
    let e = run(&inp, &common::quiet()).unwrap_err().to_string();
    assert!(
        e.contains("missing required key 'dtmax'") && !e.contains(":0:"),
        "{e}"
    );
}
