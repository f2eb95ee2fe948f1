//! Tree-gravity force error against wall time for θ = 0.3 … 1.0, on a uniform sphere of N
//! particles (default 10⁵), against direct summation; writes
//! examples/output/gravity_accuracy.{csv,png}.
//!
//!     cargo run --release --example gravity_accuracy [-- N]

use sph::gravity::{direct::direct, fmm::softened};
use sph::plot::{Series, loglog};
use sph::setup::sphere::random_uniform_sphere;
use std::path::Path;
use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    let t = Instant::now();
    let (p, tree) = random_uniform_sphere(n, 0x9E3779B97F4A7C15);
    let tbuild = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (ad, _) = direct(&p, 1.0);
    let tdirect = t.elapsed().as_secs_f64();
    println!("N = {n}: set-up and tree build {tbuild:.3} s, direct summation {tdirect:.2} s");
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/output");
    std::fs::create_dir_all(&out).unwrap();
    let mut csv = String::from("N,theta,wall_s,rms_rel_err,max_rel_err,speedup_vs_direct\n");
    let mut pts = Vec::new();
    for theta in [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0] {
        let (mut acc, mut pot) = (Vec::new(), Vec::new());
        softened(&p, &tree, theta, 1.0, &mut acc, &mut pot); // warm
        let t = Instant::now();
        softened(&p, &tree, theta, 1.0, &mut acc, &mut pot);
        let w = t.elapsed().as_secs_f64();
        let (mut s2, mut mx) = (0.0, 0.0f64);
        for i in 0..n {
            let e = (acc[i] - ad[i]).norm() / ad[i].norm();
            s2 += e * e;
            mx = mx.max(e);
        }
        let rms = (s2 / n as f64).sqrt();
        println!(
            "theta {theta:.1}: {w:.3} s ({:.3e} particles/s, {:.0}x direct), rms {rms:.3e}, max {mx:.3e}",
            n as f64 / w,
            tdirect / w
        );
        csv += &format!("{n},{theta},{w:.4},{rms:.4e},{mx:.4e},{:.1}\n", tdirect / w);
        pts.push((w, rms));
    }
    std::fs::write(out.join("gravity_accuracy.csv"), csv).unwrap();
    loglog(
        &out.join("gravity_accuracy.png"),
        &format!("Tree gravity: RMS force error against wall time, N = {n} (θ = 0.3 … 1.0)"),
        "wall-clock time per evaluation [s] (2 cores)",
        "RMS relative force error",
        &[Series {
            label: "sph FMM (octupole, mutual)".into(),
            points: pts,
            color: (30, 90, 200),
            line: true,
        }],
    )
    .unwrap();
    println!("wrote {}/gravity_accuracy.csv and .png", out.display());
}
