//! Error against run time for the Sod shock tube: L1(ρ) at t = 0.2 against wall-clock seconds for
//! several resolutions and both kernels, with Phantom's four points (nx = 32…256, measured on a
//! machine like ours, ../shared/reference/phantom/README.md) on the same axes.
//!
//!     cargo run --release --example work_precision [-- nx,nx,...]
//!
//! Writes examples/output/sod_work_precision.csv and .png.

use sph::exact::riemann::{Riemann, l1_errors};
use sph::plot::{Series, loglog};
use std::path::Path;

/// Phantom (quintic, h_fact 1.0, global dt, 2 threads): (nx, wall s, L1 ρ, L1 vx, L1 P).
const PHANTOM: [(usize, f64, f64, f64, f64); 4] = [
    (32, 15.7, 2.078e-2, 3.770e-2, 1.589e-2),
    (64, 59.0, 1.102e-2, 2.352e-2, 8.844e-3),
    (128, 229.9, 6.065e-3, 1.159e-2, 4.490e-3),
    (256, 938.3, 3.390e-3, 6.494e-3, 2.310e-3),
];

fn run_one(kernel: &str, hfact: f64, nx: usize) -> (f64, [f64; 3], u64, usize) {
    let dir = std::env::temp_dir().join(format!("sph-wp-{kernel}-{nx}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let setup = format!(
        "scene = \"sod\"\nnx = {nx}\nny = 24\nkernel = \"{kernel}\"\nhfact = {hfact:?}\ntmax = 0.2\ndtmax = 0.2\n"
    );
    std::fs::write(dir.join("wp.setup"), setup).unwrap();
    sph::setup::run_setup("sod", &dir.join("wp")).unwrap();
    let s = sph::simulation::run(
        &dir.join("wp.in"),
        &sph::simulation::RunOptions { quiet: true },
    )
    .unwrap();
    let st = sph::io::snapshot::read_state(s.dumps.last().unwrap()).unwrap();
    let ex = Riemann::sod(st.eos.gamma());
    let e = l1_errors(&st, &ex, -0.4, 0.4);
    let _ = std::fs::remove_dir_all(&dir);
    (s.wall, e, s.steps, s.npart)
}

fn main() {
    let nxs: Vec<usize> = std::env::args()
        .nth(1)
        .map(|a| a.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| vec![32, 64, 128]);
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/output");
    std::fs::create_dir_all(&out).unwrap();
    let mut csv = String::from("code,kernel,hfact,nx,npart,steps,wall_s,L1_rho,L1_vx,L1_P\n");
    for (nx, w, r, v, p) in PHANTOM {
        csv += &format!("phantom,quintic,1.0,{nx},,,{w},{r},{v},{p}\n");
    }
    let mut series = vec![Series {
        label: "Phantom (quintic, h_fact 1.0)".into(),
        points: PHANTOM.iter().map(|p| (p.1, p.2)).collect(),
        color: (200, 30, 30),
        line: true,
    }];
    for (kernel, hfact, color) in [
        ("cubic", 1.2, (30, 90, 200)),
        ("quintic", 1.0, (20, 150, 60)),
    ] {
        let mut pts = Vec::new();
        for &nx in &nxs {
            let (wall, e, steps, n) = run_one(kernel, hfact, nx);
            println!(
                "sph {kernel:<7} nx = {nx:>4}  N = {n:>7}  steps {steps:>5}  wall {wall:>8.2} s  L1 rho {:.3e}  vx {:.3e}  P {:.3e}  ({:.3e} particle-updates/s)",
                e[0],
                e[1],
                e[2],
                n as f64 * steps as f64 / wall
            );
            csv += &format!(
                "sph,{kernel},{hfact},{nx},{n},{steps},{wall:.3},{:.5e},{:.5e},{:.5e}\n",
                e[0], e[1], e[2]
            );
            pts.push((wall, e[0]));
        }
        series.push(Series {
            label: format!("sph ({kernel}, h_fact {hfact})"),
            points: pts,
            color,
            line: true,
        });
    }
    std::fs::write(out.join("sod_work_precision.csv"), &csv).unwrap();
    loglog(
        &out.join("sod_work_precision.png"),
        "Sod shock tube at t = 0.2: error against run time (2 cores)",
        "wall-clock time [s]",
        "L1(density), -0.4 < x < 0.4",
        &series,
    )
    .unwrap();
    println!("wrote {}/sod_work_precision.csv and .png", out.display());
}
