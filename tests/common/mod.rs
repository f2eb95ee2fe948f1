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
    let mut text = String::new();
    for line in sc.template.lines() {
        let key = line.split('=').next().unwrap_or("").trim();
        match overrides.iter().find(|(k, _)| *k == key) {
            Some((k, v)) if !line.trim_start().starts_with('#') => text += &format!("{k} = {v}\n"),
            _ => {
                text += line;
                text += "\n";
            }
        }
    }
    let pre = dir.join(prefix);
    std::fs::write(dir.join(format!("{prefix}.setup")), text).unwrap();
    sph::setup::run_setup(scene, &pre).unwrap();
    dir.join(format!("{prefix}.in"))
}

pub fn quiet() -> sph::simulation::RunOptions {
    sph::simulation::RunOptions { quiet: true }
}
