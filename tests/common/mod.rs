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
    let sc = sph::setup::find(scene).unwrap();
    let text = sph::setup::scene::with_overrides(sc.template, overrides);
    let pre = dir.join(prefix);
    std::fs::write(dir.join(format!("{prefix}.setup")), text).unwrap();
    sph::setup::run_setup(scene, &pre).unwrap();
    dir.join(format!("{prefix}.in"))
}

pub fn quiet() -> sph::simulation::RunOptions {
    sph::simulation::RunOptions { quiet: true }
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
