//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// `../shared/reference/phantom` (or $SPH_REFERENCE_DIR). Absent: skip with a message, except
/// under CI (`CI=true`), where its absence is a failure.
pub fn reference_dir() -> Option<PathBuf> {
    let dir = std::env::var("SPH_REFERENCE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/phantom")
        });
    if dir.is_dir() {
        return Some(dir);
    }
    if std::env::var("CI").as_deref() == Ok("true") {
        panic!("reference directory {} is missing under CI", dir.display());
    }
    eprintln!("SKIP: reference directory {} not found", dir.display());
    None
}

/// A fresh scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sph-test-{}-{}", name, std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Write a scene's .setup with some keys changed, run `sph setup`, return the .in path.
pub fn setup_scene(dir: &Path, scene: &str, prefix: &str, overrides: &[(&str, &str)]) -> PathBuf {
    sph::setup::setup_with_overrides(scene, &dir.join(prefix), overrides)
        .unwrap()
        .infile
}

pub fn quiet() -> sph::simulation::RunOptions {
    sph::simulation::RunOptions { quiet: true }
}

/// Run a scene on 1 and on 2 threads and assert that the last dumps and the `.ev` files are
/// identical (the fixed-order sums).
pub fn assert_thread_independent(scene: &str, prefix: &str, overrides: &[(&str, &str)]) {
    let (d1, ev1) = run_on_threads(1, scene, prefix, overrides);
    let (d2, ev2) = run_on_threads(2, scene, prefix, overrides);
    assert!(d1 == d2, "{scene}: dumps differ between 1 and 2 threads");
    assert_eq!(
        ev1, ev2,
        "{scene}: .ev files differ between 1 and 2 threads"
    );
}

/// Set up a scene and run it on a pool of `threads` threads; returns the last dump (file id
/// cleared: it holds the wall-clock date) and the `.ev` text, for thread-independence checks.
pub fn run_on_threads(
    threads: usize,
    scene: &str,
    prefix: &str,
    overrides: &[(&str, &str)],
) -> (sph::io::dump::Dump, String) {
    let dir = scratch(&format!("{scene}-threads{threads}"));
    let inp = setup_scene(&dir, scene, prefix, overrides);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let s = pool.install(|| sph::simulation::run(&inp, &quiet()).unwrap());
    let mut d = sph::io::snapshot::read_dump(s.dumps.last().unwrap()).unwrap();
    d.fileid.clear();
    let ev = std::fs::read_to_string(dir.join(format!("{prefix}01.ev"))).unwrap();
    (d, ev)
}

/// A figure is a PNG of the expected size that is not blank: it decodes, is `w` × `h`, and has
/// a good share of pixels that are not the background (axes, text, curves).
pub fn assert_figure(path: &Path, w: u32, h: u32) {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: not a readable PNG: {e}", path.display()))
        .to_rgb8();
    assert_eq!(img.dimensions(), (w, h), "{}", path.display());
    let bg = *img.get_pixel(0, 0);
    let inked = img.pixels().filter(|p| **p != bg).count();
    let share = inked as f64 / (w * h) as f64;
    assert!(
        share > 0.01 && share < 0.9,
        "{}: {:.3} of the pixels differ from the background",
        path.display(),
        share
    );
}

/// A blast's shock radius about the origin: the density-weighted mean radius of the densest 1%
/// of the particles.
pub fn shock_radius(st: &sph::state::State) -> f64 {
    let p = &st.parts;
    let mut r: Vec<(f64, f64)> = (0..p.len())
        .map(|i| (st.rho_from_h(i), p.pos[i].norm()))
        .collect();
    r.sort_by(|a, b| b.0.total_cmp(&a.0));
    let top = &r[..(p.len() / 100).max(1)];
    top.iter().map(|x| x.0 * x.1).sum::<f64>() / top.iter().map(|x| x.0).sum::<f64>()
}

/// The `sph` binary built with the tests.
pub fn sph() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_sph"))
}

/// Run a command that must succeed (its stderr is the failure message); its stdout.
pub fn ok(cmd: &mut std::process::Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// A dump's bytes after its file id (the first record holds the wall-clock date).
pub fn dump_body(path: &Path) -> Vec<u8> {
    let b = std::fs::read(path).unwrap();
    // record 1: int32 marker, int32 tag check ... record 2 (fileid): 4 + 100 + 4 bytes
    let first = 4 + u32::from_le_bytes(b[0..4].try_into().unwrap()) as usize + 4;
    b[first + 4 + 100 + 4..].to_vec()
}

/// Start `sph run -q inp`, kill it (SIGKILL) as soon as `dir/dump` exists, and check that it
/// had not got as far as `dir/last` (else the kill proves nothing).
pub fn run_and_kill_at(dir: &Path, inp: &Path, dump: &str, last: &str) {
    let mut child = sph().arg("run").arg("-q").arg(inp).spawn().unwrap();
    let t0 = std::time::Instant::now();
    while !dir.join(dump).exists() {
        assert!(t0.elapsed().as_secs() < 120, "no dump {dump}");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !dir.join(last).exists(),
        "the run finished before it was killed: the test proves nothing"
    );
}

/// Append sph's own keys to a `.in`.
pub fn add_keys(inp: &Path, lines: &[&str]) {
    let mut t = std::fs::read_to_string(inp).unwrap();
    t += "\n# added by the test\n";
    for l in lines {
        t += l;
        t += "\n";
    }
    std::fs::write(inp, t).unwrap();
}

/// Dumps `<prefix>_NNNNN` for each k of `ks` are byte-identical (after the file id) in the
/// uninterrupted run's directory `a` and the killed-and-restarted run's `b`.
pub fn assert_same_dumps(a: &Path, b: &Path, prefix: &str, ks: std::ops::RangeInclusive<u32>) {
    for k in ks {
        let name = format!("{prefix}_{k:05}");
        assert_eq!(
            dump_body(&a.join(&name)),
            dump_body(&b.join(&name)),
            "{name} differs between the uninterrupted and the killed-and-restarted run"
        );
    }
}

/// Gas not accreted plus the sinks: the mass a run with sinks conserves.
pub fn total_mass(st: &sph::state::State) -> f64 {
    let p = &st.parts;
    let gas: f64 = (0..p.len())
        .filter(|&i| p.h[i] > 0.0)
        .map(|i| p.mass(i))
        .sum();
    gas + st.sinks.iter().map(|s| s.mass).sum::<f64>()
}
