//! The `sph` binary: help, scene list, and bad input refused with one line, a non-zero exit and
//! no partial output file.

mod common;
use common::{ok, sph};
use std::process::Command;

fn fails_with(cmd: &mut Command, needle: &str) {
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains(needle), "expected '{needle}' in: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn help_and_list() {
    for args in [
        vec!["--help"],
        vec!["setup", "--help"],
        vec!["run", "--help"],
        vec!["info", "--help"],
    ] {
        let out = sph().args(&args).output().unwrap();
        assert!(out.status.success());
        assert!(String::from_utf8_lossy(&out.stdout).contains("Usage"));
    }
    let out = sph().args(["setup", "--list"]).output().unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("sod") && s.contains("sedov"));
}

#[test]
fn bad_input_is_refused_cleanly() {
    let dir = common::scratch("cli");
    fails_with(
        sph().args(["setup", "nosuch", "x"]).current_dir(&dir),
        "unknown scene 'nosuch'",
    );
    assert!(
        std::fs::read_dir(&dir).unwrap().next().is_none(),
        "files left behind"
    );
    // a .setup with an unknown key and one with a wrong type
    std::fs::write(dir.join("s.setup"), "scene = \"sod\"\nnx = 16\nfoo = 3\n").unwrap();
    fails_with(
        sph().args(["setup", "sod", "s"]).current_dir(&dir),
        "s.setup:3: unknown key 'foo'",
    );
    std::fs::write(dir.join("s.setup"), "scene = \"sod\"\nnx = \"many\"\n").unwrap();
    fails_with(
        sph().args(["setup", "sod", "s"]).current_dir(&dir),
        "s.setup:2: 'nx' expects a integer",
    );
    std::fs::remove_file(dir.join("s.setup")).unwrap();
    // a good setup, then broken .in files
    std::fs::write(
        dir.join("t.setup"),
        "scene = \"sod\"\nnx = 8\nny = 4\ntmax = 0.01\ndtmax = 0.01\n",
    )
    .unwrap();
    assert!(
        sph()
            .args(["setup", "sod", "t"])
            .current_dir(&dir)
            .status()
            .unwrap()
            .success()
    );
    let good = std::fs::read_to_string(dir.join("t.in")).unwrap();
    let lines: Vec<&str> = good.lines().collect();
    let k = lines.iter().position(|l| l.contains(" nmax =")).unwrap();
    let mut bad = lines.clone();
    bad[k] = "                 foo =          12    ! what";
    std::fs::write(dir.join("bad.in"), bad.join("\n")).unwrap();
    fails_with(
        sph().args(["run", "bad.in"]).current_dir(&dir),
        &format!("bad.in:{}: unknown key 'foo'", k + 1),
    );
    let mut bad = lines.clone();
    bad[k] = "                nmax =        many    ! what";
    std::fs::write(dir.join("bad.in"), bad.join("\n")).unwrap();
    fails_with(
        sph().args(["run", "bad.in"]).current_dir(&dir),
        "'nmax' expects an integer",
    );
    // the several-rank stage asked for by a value that names none
    fails_with(
        sph()
            .args(["run", "t.in"])
            .env("SPH_DISTRIBUTED", "yes")
            .current_dir(&dir),
        "SPH_DISTRIBUTED = 'yes': expected 0",
    );
    assert!(!dir.join("t_00000").exists());
    // missing and truncated dumps
    let missing = good.replace("t_00000.tmp", "nothere_00000");
    std::fs::write(dir.join("m.in"), missing).unwrap();
    fails_with(
        sph().args(["run", "m.in"]).current_dir(&dir),
        "nothere_00000",
    );
    let bytes = std::fs::read(dir.join("t_00000.tmp")).unwrap();
    std::fs::write(dir.join("cut_00000"), &bytes[..bytes.len() / 2]).unwrap();
    std::fs::write(dir.join("c.in"), good.replace("t_00000.tmp", "cut_00000")).unwrap();
    fails_with(sph().args(["run", "c.in"]).current_dir(&dir), "truncated");
    assert!(!dir.join("cut_00001").exists());
    // info on our dump and on a Phantom dump
    let out = sph()
        .args(["info", "t_00000.tmp"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && s.contains("adiabatic") && s.contains("block 1"),
        "{s}"
    );
    if let Some(r) = common::reference_dir() {
        let out = sph()
            .arg("info")
            .arg(r.join("r2sphere_n30k_dump00008_sink"))
            .output()
            .unwrap();
        let s = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && s.contains("barotropic") && s.contains("sinks 1"),
            "{s}"
        );
    }
}

#[test]
fn nmax_zero_writes_one_full_dump() {
    let dir = common::scratch("nmax0");
    // ny = 16: the kernel (3h of the right state) must fit in half the periodic cross-section
    let inp = common::setup_scene(&dir, "sod", "z", &[("nx", "8"), ("ny", "16")]);
    let text = std::fs::read_to_string(&inp)
        .unwrap()
        .replace("nmax =          -1", "nmax =           0");
    std::fs::write(&inp, text).unwrap();
    let s = sph::simulation::run(&inp, &common::quiet()).unwrap();
    assert_eq!(s.steps, 0);
    assert_eq!(s.dumps.len(), 1);
    let st = sph::io::snapshot::read_state(&s.dumps[0]).unwrap();
    assert!(st.derived.divv.len() == st.parts.len());
}

/// `sph analyse disc` on the `shu` scene's initial dump (a seed sink in a cloud at rest): a
/// table, a CSV and a PNG, and no disc; on a dump without sinks, one clear line.
#[test]
fn analyse_disc_reports_and_refuses_dumps_without_sinks() {
    let dir = common::scratch("cli-disc");
    common::setup_scene(&dir, "shu", "sh", &[("n_particles", "2000")]);
    let dump = dir.join("sh_00000.tmp");
    let so = ok(sph()
        .args(["analyse", "disc"])
        .arg(&dump)
        .args(["--out"])
        .arg(dir.join("d")));
    assert!(so.contains("sink 1: mass 2.0000e-3 Msun"), "{so}");
    assert!(so.contains("no rotationally supported disc"), "{so}");
    let csv = std::fs::read_to_string(dir.join("d_disc1.csv")).unwrap();
    assert_eq!(csv.lines().count(), 21);
    assert!(std::fs::metadata(dir.join("d_disc1.png")).unwrap().len() > 10_000);
    common::setup_scene(&dir, "sedov", "sd", &[("nx", "8")]);
    fails_with(
        sph()
            .args(["analyse", "disc"])
            .arg(dir.join("sd_00000.tmp")),
        "holds no sink particles",
    );
}

/// A dump too large for the memory available is refused before it is read (one line with the
/// numbers, exit 2), by `sph run` and `sph info` alike, and nothing is written.
#[test]
fn a_dump_that_does_not_fit_in_memory_is_refused() {
    let dir = common::scratch("cli-memory");
    std::fs::write(
        dir.join("t.setup"),
        "scene = \"sod\"\nnx = 8\nny = 4\ntmax = 0.01\ndtmax = 0.01\n",
    )
    .unwrap();
    ok(sph().args(["setup", "sod", "t"]).current_dir(&dir));
    let before: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    for args in [vec!["run", "t.in"], vec!["info", "t_00000.tmp"]] {
        fails_with(
            sph()
                .args(&args)
                .env("SPH_MEMORY_AVAILABLE", "1000")
                .current_dir(&dir),
            "t_00000.tmp: holds",
        );
    }
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), before.len());
    // with the memory there, the same commands go
    ok(sph().args(["info", "t_00000.tmp"]).current_dir(&dir));
}
