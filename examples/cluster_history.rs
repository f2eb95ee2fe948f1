//! Sinks against time in `cluster` runs (issue 16): for each run directory given (a `cluster`
//! scene run with prefix `c`), the number of sinks and their total mass at every dump, in units
//! of the cloud's free-fall time (tmax / tmax_tff from the `.setup`). By hand:
//!
//!     cargo run --release --example cluster_history -- DIR [DIR ...]
use sph::units::SOLARM;
use std::path::Path;

fn main() {
    for dir in std::env::args().skip(1) {
        let dir = Path::new(&dir);
        let setup = std::fs::read_to_string(dir.join("c.setup")).expect("c.setup");
        let key = |k: &str| -> f64 {
            setup
                .lines()
                .find(|l| l.trim_start().starts_with(k))
                .and_then(|l| l.split('=').nth(1))
                .and_then(|v| v.split('#').next())
                .and_then(|v| v.trim().parse().ok())
                .unwrap_or_else(|| panic!("{k} in c.setup"))
        };
        let prm = sph::params::Params::read(&dir.join("c.in")).expect("c.in");
        let tff = prm.tmax / key("tmax_tff");
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().to_string())
            .filter(|n| n.starts_with("c_") && n.len() == 7)
            .collect();
        names.sort();
        println!("{}: t/t_ff, sinks, total sink mass [Msun]", dir.display());
        for n in names {
            let st = sph::io::snapshot::read_state(&dir.join(&n)).unwrap();
            let m: f64 =
                (st.sinks.iter().map(|s| s.mass).sum::<f64>() + 0.0) * st.units.umass / SOLARM;
            println!("{:.3} {} {:.4}", st.time / tff, st.sinks.len(), m);
        }
    }
}
