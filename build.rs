//! Embed the 7-character git commit in the dump file id (as Phantom writes its own), when the
//! source is a git checkout.

fn main() {
    let sha = std::process::Command::new("git")
        .args(["rev-parse", "--short=7", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .filter(|s| s.len() == 7);
    if let Some(s) = sha {
        println!("cargo:rustc-env=SPH_GIT_SHA={s}");
    }
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/refs/heads");
}
