//! Noh's implosion (issue 7): error against resolution and wall time, for both forms of the
//! viscosity (the scene's `viscosity`: "reconstructed", the default, and "phantom", Phantom's
//! own). For each N, set up the `noh` scene, run it to t = 0.6 and measure the shock position
//! against t/3 and the post-shock density against 64 (`sph::exact::noh::errors`); writes
//! examples/output/noh_convergence.csv and .png (errors against wall time). By hand, not in CI
//! (minutes):
//!
//!     cargo run --release --example noh_convergence -- 8000 30000 100000 250000

use sph::plot::{PALETTE, Series, loglog};
use std::path::Path;

fn main() {
    let ns: Vec<String> = std::env::args().skip(1).collect();
    let ns = if ns.is_empty() {
        vec!["8000".into(), "30000".into(), "100000".into()]
    } else {
        ns
    };
    let out = Path::new("examples/output");
    std::fs::create_dir_all(out).unwrap();
    let mut csv = String::from(
        "viscosity,n_requested,npart,steps,wall_s,shock_over_t3,plateau_over_64,rho_centre,u_centre\n",
    );
    let forms = ["reconstructed", "phantom"];
    let mut series = Vec::new();
    for (f, form) in forms.iter().enumerate() {
        let (mut shock, mut plateau) = (Vec::new(), Vec::new());
        for n in &ns {
            let dir = out.join(format!("noh_{form}_N{n}"));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            let viscosity = format!("\"{form}\"");
            let over = [("n_particles", n.as_str()), ("viscosity", &viscosity)];
            let f = sph::setup::setup_with_overrides("noh", &dir.join("n"), &over).unwrap();
            let opts = sph::simulation::RunOptions { quiet: true };
            let s = sph::simulation::run(&f.infile, &opts).unwrap();
            let st = sph::io::snapshot::read_state(s.dumps.last().unwrap()).unwrap();
            let e = sph::exact::noh::errors(&st);
            println!(
                "{form}: N = {}: {} steps, {:.1} s; shock {:+.1}% of t/3, post-shock density {:+.1}% of 64, centre u {:.3}",
                st.parts.len(),
                s.steps,
                s.wall,
                100.0 * (e.shock - 1.0),
                100.0 * (e.plateau - 1.0),
                e.u_centre
            );
            csv += &format!(
                "{form},{n},{},{},{:.2},{:.5},{:.5},{:.4},{:.4}\n",
                st.parts.len(),
                s.steps,
                s.wall,
                e.shock,
                e.plateau,
                e.rho_centre,
                e.u_centre
            );
            shock.push((s.wall, (e.shock - 1.0).abs()));
            plateau.push((s.wall, (1.0 - e.plateau).abs()));
        }
        series.push(Series {
            label: format!("{form} viscosity: |shock radius / (t/3) - 1|"),
            points: shock,
            color: PALETTE[2 * f],
            line: true,
        });
        series.push(Series {
            label: format!("{form} viscosity: |1 - post-shock density / 64|"),
            points: plateau,
            color: PALETTE[2 * f + 1],
            line: true,
        });
    }
    std::fs::write(out.join("noh_convergence.csv"), csv).unwrap();
    loglog(
        &out.join("noh_convergence.png"),
        "Noh implosion at t = 0.6: error against wall time (2 threads)",
        "wall time [s]",
        "relative error",
        &series,
    )
    .unwrap();
    println!("wrote examples/output/noh_convergence.csv and .png");
}
