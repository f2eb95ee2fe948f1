//! Wall time per full step against N for the r2sphere collapse with self-gravity (issue 5
//! item 3): `cargo run --release --example scaling [-- N...]` (default 1e4 3e4 1e5 3e5 1e6),
//! on the threads rayon is given (RAYON_NUM_THREADS). For each N: set up the scene, run
//! `nmax = 0` (start-up: reading, first tree and derivatives) and `nmax = STEPS`; the step
//! time is the difference over STEPS, as in the Phantom reference. Peak memory per particle is
//! read from the kernel's high-water mark of this process after each N (so it is the largest
//! run so far; the N grow). Writes examples/output/scaling.{csv,png}, the PNG with a
//! N log N line through the first point.
use sph::plot::{Series, loglog};
use std::path::Path;

const STEPS: i64 = 3;

fn run(dir: &Path, n: usize, nmax: i64) -> (f64, usize) {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    let nstr = n.to_string();
    let f = sph::setup::setup_with_overrides("r2sphere", &dir.join("s"), &[("n_particles", &nstr)])
        .unwrap();
    let inp = std::fs::read_to_string(&f.infile).unwrap();
    let inp = inp.replace("nmax =          -1", &format!("nmax = {nmax:>11}"));
    std::fs::write(&f.infile, inp).unwrap();
    let s = sph::simulation::run(&f.infile, &sph::simulation::RunOptions { quiet: true }).unwrap();
    (s.wall, s.npart)
}

/// Peak resident memory of this process so far, bytes (VmHWM).
fn peak_rss() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb * 1024.0)
}

fn main() {
    let ns: Vec<usize> = {
        let a: Vec<usize> = std::env::args()
            .skip(1)
            .filter_map(|s| s.parse::<f64>().ok().map(|x| x as usize))
            .collect();
        if a.is_empty() {
            vec![10_000, 30_000, 100_000, 300_000, 1_000_000]
        } else {
            a
        }
    };
    let out = Path::new("examples/output");
    std::fs::create_dir_all(out).unwrap();
    let tmp = std::env::temp_dir().join(format!("sph-scaling-{}", std::process::id()));
    let threads = rayon::current_num_threads();
    let mut csv =
        String::from("n,threads,startup_s,step_s,updates_per_s,peak_rss_bytes_per_particle\n");
    let mut pts = Vec::new();
    for &n in &ns {
        let (w0, npart) = run(&tmp, n, 0);
        let (w1, _) = run(&tmp, n, STEPS);
        let step = (w1 - w0) / STEPS as f64;
        let rss = peak_rss() / npart as f64;
        println!(
            "N = {npart:>8}: start-up {w0:7.2} s, {step:8.4} s per step, {:.3e} updates/s, peak {rss:.0} B/particle",
            npart as f64 / step
        );
        csv += &format!(
            "{npart},{threads},{w0:.4},{step:.5},{:.4e},{rss:.1}\n",
            npart as f64 / step
        );
        pts.push((npart as f64, step));
    }
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::write(out.join("scaling.csv"), csv).unwrap();
    let (n0, t0) = pts[0];
    let nlogn: Vec<(f64, f64)> = pts
        .iter()
        .map(|&(n, _)| (n, t0 * n * n.ln() / (n0 * n0.ln())))
        .collect();
    loglog(
        &out.join("scaling.png"),
        &format!("r2sphere with self-gravity, {threads} threads: time per full step"),
        "N (particles)",
        "wall time per step [s]",
        &[
            Series {
                label: "sph".into(),
                points: pts,
                color: (200, 30, 30),
                line: true,
            },
            Series {
                label: "∝ N log N".into(),
                points: nlogn,
                color: (120, 120, 120),
                line: true,
            },
        ],
    )
    .unwrap();
    println!("wrote examples/output/scaling.csv and scaling.png");
}
