//! Issue 7: runs that survive a crash, guards that diagnose, and degenerate inputs that are
//! either handled or refused with one line.

mod common;
use common::{ok, sph};
use sph::io::snapshot::{self, read_state};
use sph::params::Params;
use std::path::Path;

fn sedov(dir: &Path, nx: &str) -> std::path::PathBuf {
    common::setup_scene(
        dir,
        "sedov",
        "s",
        &[("nx", nx), ("tmax", "0.06"), ("dtmax", "0.01")],
    )
}

#[test]
fn kill_9_then_rerun_is_bit_identical_to_an_uninterrupted_run() {
    let a = common::scratch("kill-a");
    let inp_a = sedov(&a, "20");
    ok(sph().arg("run").arg("-q").arg(&inp_a));
    let b = common::scratch("kill-b");
    let inp_b = sedov(&b, "20");
    // kill as soon as the second dump is there (the run is then mid-way, between dumps)
    common::run_and_kill_at(&b, &inp_b, "s_00002", "s_00006");
    // nothing half-written: every dump there reads, and no temporary file is left visible
    for e in std::fs::read_dir(&b).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if name.starts_with("s_0") && !name.ends_with(".tmp") && !name.ends_with(".tmpwrite") {
            read_state(&p).unwrap_or_else(|e| panic!("{name} does not read after kill -9: {e}"));
        }
    }
    let prm = Params::read(&inp_b).unwrap();
    assert!(prm.dumpfile.starts_with("s_0000"), "{}", prm.dumpfile);
    ok(sph().arg("run").arg("-q").arg(&inp_b));
    common::assert_same_dumps(&a, &b, "s", 3..=6);
}

#[test]
fn a_step_below_dtmin_stops_with_the_particle_and_criterion_and_a_crash_dump() {
    let dir = common::scratch("dtmin");
    let inp = sedov(&dir, "12");
    common::add_keys(&inp, &["dtmin = 0.009"]);
    let o = sph().arg("run").arg("-q").arg(&inp).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    let line = err.lines().find(|l| l.starts_with("error:")).unwrap();
    assert!(line.contains("fell below dtmin"), "{line}");
    assert!(line.contains("criterion of particle"), "{line}");
    assert!(line.contains("s_crash"), "{line}");
    assert!(line.contains("last good dump"), "{line}");
    // the crash dump and the last good dump both read
    read_state(&dir.join("s_crash")).unwrap();
    read_state(&dir.join("s_00000")).unwrap();
    // and the .in still points at a good dump
    assert_eq!(Params::read(&inp).unwrap().dumpfile, "s_00000");
}

#[test]
fn bad_tolerance_keys_are_refused_with_the_key() {
    let dir = common::scratch("badkeys");
    let inp = sedov(&dir, "8");
    common::add_keys(&inp, &["dtmin = -1"]);
    let o = sph().arg("run").arg(&inp).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("'dtmin'") && err.contains("s.in"), "{err}");
}

/// Read the setup's dump of a small r²-sphere, change it, write it back.
fn edit_dump(dir: &Path, f: impl FnOnce(&mut sph::state::State)) -> std::path::PathBuf {
    let inp = common::setup_scene(
        dir,
        "r2sphere",
        "c",
        &[
            ("n_particles", "3000"),
            ("tmax_tff", "0.002"),
            ("dtmax_tff", "0.001"),
        ],
    );
    let dump = dir.join("c_00000.tmp");
    let mut st = read_state(&dump).unwrap();
    f(&mut st);
    let hp = Params::read(&inp).unwrap().header_params();
    let d = snapshot::to_dump(&st, &hp, true, &snapshot::fileid(true, st.gravity, "test"));
    std::fs::write(&dump, d.to_bytes()).unwrap();
    inp
}

fn set_nmax(inp: &Path, n: i64) {
    let mut prm = Params::read(inp).unwrap();
    prm.nmax = n;
    let t = prm.to_in_string(
        sph::params::InLayout {
            gravity: true,
            sinks_section: true,
        },
        "test",
    );
    std::fs::write(inp, t).unwrap();
}

#[test]
fn two_particles_at_one_position_run_on() {
    let dir = common::scratch("twins");
    let inp = edit_dump(&dir, |st| {
        st.parts.pos[1] = st.parts.pos[0];
        st.parts.vel[1] = st.parts.vel[0];
    });
    set_nmax(&inp, 5);
    let s = sph::simulation::run(&inp, &common::quiet()).unwrap();
    let st = read_state(s.dumps.last().unwrap()).unwrap();
    assert!(st.parts.pos.iter().all(|x| x.iter().all(|c| c.is_finite())));
    // the pair is pushed apart by pressure, not flung out: no particle faster than 10× the
    // sound speed (the cloud starts at rest)
    let vmax = st.parts.vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let cs = st.eos.polyk().sqrt();
    assert!(vmax < 10.0 * cs, "vmax {vmax} vs cs {cs}");
}

/// A particle a million cloud radii away: the tree, the h–ρ solve (its kernel must reach the
/// whole cloud) and the step cope. Its kernel then spans the cloud, and SPH pushes it outward
/// with its own pressure, c_s²/h ~ 10⁶ × the cloud's pull G M/d² here (an isolated particle in
/// SPH): the push is balanced by the cloud's reaction, so total momentum stays zero to
/// round-off; it stays slow (below c_s); and it does not set the timestep: five steps take the
/// run as far as they take the same cloud without it.
#[test]
fn a_particle_a_million_cloud_radii_away_conserves_momentum_and_sets_no_step() {
    let run_far = |name: &str, far: bool| {
        let dir = common::scratch(name);
        let mut d = 0.0;
        let inp = edit_dump(&dir, |st| {
            if far {
                let r = st.parts.pos.iter().map(|x| x.norm()).fold(0.0, f64::max);
                d = 1e6 * r;
                st.parts.pos[7] = sph::particles::V3::new(d, 0.0, 0.0);
                st.parts.vel[7] = sph::particles::V3::zeros();
            }
        });
        set_nmax(&inp, 5);
        let s = sph::simulation::run(&inp, &common::quiet()).unwrap();
        (read_state(s.dumps.last().unwrap()).unwrap(), d)
    };
    let (st, d) = run_far("far", true);
    let (near, _) = run_far("far-none", false);
    let i = st.parts.iorig.iter().position(|&k| k == 8).unwrap();
    let (x, v) = (st.parts.pos[i], st.parts.vel[i]);
    assert!(x.iter().all(|c| c.is_finite()) && v.iter().all(|c| c.is_finite()));
    assert!(d > 0.0);
    let cs = st.eos.polyk().sqrt();
    assert!(v.norm() < cs, "v = {v:?}, c_s = {cs}");
    let t = sph::energies::totals(&st);
    let p = &st.parts;
    let sum_mv: f64 = (0..p.len()).map(|k| p.mass(k) * p.vel[k].norm()).sum();
    assert!(
        t.totmom() < 1e-10 * sum_mv,
        "|P| = {} against sum m|v| = {sum_mv}",
        t.totmom()
    );
    assert!(
        (st.time / near.time - 1.0).abs() < 1e-3,
        "5 steps reach t = {} with it, {} without",
        st.time,
        near.time
    );
}

/// `sph run` on the edited dump: one line on stderr, `error: <file>: ...`, exit code 2.
fn refused(name: &str, f: impl FnOnce(&mut sph::state::State), needle: &str) {
    let dir = common::scratch(name);
    let inp = edit_dump(&dir, f);
    let o = sph().arg("run").arg(&inp).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{name}: {o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{name}: {err}");
    assert!(
        err.starts_with("error: ") && err.contains("c_00000.tmp"),
        "{err}"
    );
    assert!(err.contains(needle), "{name}: {err}");
}

#[test]
fn zero_or_negative_mass_zero_h_and_empty_dumps_are_refused_in_one_line() {
    refused("mass0", |st| st.parts.massoftype[0] = 0.0, "massoftype");
    refused("massneg", |st| st.parts.massoftype[0] = -1.0, "massoftype");
    refused("h0", |st| st.parts.h[5] = 0.0, "particle 6");
    refused(
        "empty",
        |st| {
            let keep: Vec<u32> = Vec::new();
            st.parts.permute(&keep);
            st.derived = Default::default();
        },
        "no particles",
    );
}

#[test]
fn the_conservation_watch_warns_once_past_its_tolerance() {
    let small = |name: &str| {
        let dir = common::scratch(name);
        common::setup_scene(
            &dir,
            "sedov",
            "w",
            &[("nx", "12"), ("tmax", "0.02"), ("dtmax", "0.01")],
        )
    };
    let inp = small("watch");
    // tolerances no real run meets: both warnings must fire, once each
    common::add_keys(&inp, &["tol_energy = 1e-15", "tol_momentum = 1e-30"]);
    let o = sph().arg("run").arg("-q").arg(&inp).output().unwrap();
    assert!(o.status.success(), "{o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        err.matches("warning: total energy has drifted").count(),
        1,
        "{err}"
    );
    assert_eq!(err.matches("warning: |total momentum|").count(), 1, "{err}");
    // at the defaults the same run is quiet
    let inp = small("watch-quiet");
    let o = sph().arg("run").arg("-q").arg(&inp).output().unwrap();
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("warning"),
        "{o:?}"
    );
    // a shock tube's walls push on the gas (P_L − P_R per area): no momentum warning there
    let dir = common::scratch("watch-walls");
    let inp = common::setup_scene(
        &dir,
        "sod",
        "w",
        &[("nx", "16"), ("tmax", "0.02"), ("dtmax", "0.01")],
    );
    let o = sph().arg("run").arg("-q").arg(&inp).output().unwrap();
    assert!(o.status.success(), "{o:?}");
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("warning"),
        "{o:?}"
    );
}
