//! The colliding-flows layer against the isothermal jump condition as it accumulates
//! (issue 7): one run of the `colliding-flows` scene in a narrow periodic tube, the layer
//! measured at every dump (`sph::setup::colliding_flows::layer`) against the number of stream
//! planes it has swept up. At Mach M the layer is M² denser than the streams and 1/M² of the
//! swept length thick, so its SPH density can only reach M² once it holds enough planes to be
//! several of its own smoothing lengths thick; the study shows how the density climbs toward
//! M² with the planes swept and what a resolved layer would cost. Writes
//! examples/output/colliding_layer_M{mach}.{csv,png}. By hand, not in CI:
//!
//!     cargo run --release --example colliding_layer -- MACH NX NY TMAX NDUMPS [JITTER]
//!     cargo run --release --example colliding_layer -- 100 512 8 0.004 10
//!     cargo run --release --example colliding_layer -- 5 256 8 0.15 10
//!
//! With ANALYSE_ONLY=1 the dumps of an earlier run with the same MACH and NX are measured again;
//! with IND=1 the run uses individual timesteps (`ind_timesteps = T`; outputs tagged `_ind`).

use sph::plot::{PALETTE, Series, loglog};
use std::path::{Path, PathBuf};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize, d: &str| a.get(k).cloned().unwrap_or_else(|| d.to_string());
    let (mach, nx, ny, tmax, ndumps, jitter) = (
        arg(0, "100"),
        arg(1, "512"),
        arg(2, "8"),
        arg(3, "0.004"),
        arg(4, "10"),
        arg(5, "0"),
    );
    let m: f64 = mach.parse().expect("MACH");
    let nyv: usize = ny.parse().expect("NY");
    let tm: f64 = tmax.parse().expect("TMAX");
    let nd: f64 = ndumps.parse().expect("NDUMPS");
    let out = Path::new("examples/output");
    let ind = std::env::var("IND").is_ok_and(|v| v == "1");
    let tag = if jitter.parse::<f64>().unwrap_or(0.0) > 0.0 {
        format!("M{mach}_j{jitter}")
    } else {
        format!("M{mach}")
    } + if ind { "_ind" } else { "" };
    let dir = out.join(format!("colliding_{tag}_N{nx}"));
    let dumps: Vec<PathBuf> = if std::env::var("ANALYSE_ONLY").is_ok_and(|v| v == "1") {
        let mut d: Vec<PathBuf> = std::fs::read_dir(&dir)
            .expect("no earlier run to analyse")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                let n = p.file_name().unwrap().to_string_lossy().to_string();
                n.starts_with("c_") && !n.ends_with(".tmp")
            })
            .collect();
        d.sort();
        d
    } else {
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let dtmax = format!("{}", tm / nd);
        let over = [
            ("mach", format!("{m:.1}")),
            ("nx", nx.clone()),
            ("ny", ny.clone()),
            ("tmax", tmax.clone()),
            ("dtmax", dtmax),
            ("jitter", jitter.clone()),
        ];
        let over: Vec<(&str, &str)> = over.iter().map(|(k, v)| (*k, v.as_str())).collect();
        let f = sph::setup::setup_with_overrides("colliding-flows", &dir.join("c"), &over).unwrap();
        if ind {
            let mut t = std::fs::read_to_string(&f.infile).unwrap();
            t += "\n       ind_timesteps =           T    ! individual timesteps\n";
            std::fs::write(&f.infile, t).unwrap();
        }
        let opts = sph::simulation::RunOptions { quiet: true };
        let s = sph::simulation::run(&f.infile, &opts).unwrap();
        match s.ind {
            Some(i) => println!(
                "Mach {m}: {} substeps, {} particle updates ({:.1}% active on average), {:.1} s wall",
                s.steps,
                i.updates,
                100.0 * i.updates as f64 / i.alive.max(1) as f64,
                s.wall
            ),
            None => println!("Mach {m}: {} steps, {:.1} s wall", s.steps, s.wall),
        }
        s.dumps
    };
    let per_plane = (nyv + nyv % 2).pow(2) as f64;
    let mut csv = String::from(
        "time,planes_per_side,layer_particles,median_rho,max_rho,geometric_rho,jump,overlap_h\n",
    );
    let (mut med, mut max, mut geo) = (Vec::new(), Vec::new(), Vec::new());
    let mut ratio = f64::NAN;
    for d in &dumps[1..] {
        let st = sph::io::snapshot::read_state(d).unwrap();
        let l = sph::setup::colliding_flows::layer(&st, m);
        ratio = l.ratio;
        let planes = l.count as f64 / (2.0 * per_plane);
        println!(
            "t = {:.3e}: {:6.1} planes per side in the layer, SPH rho median {:10.3} max {:10.3}, mass/volume {:8.3} (jump {:.4e}), streams overlap {:+.2} h",
            st.time, planes, l.median_rho, l.max_rho, l.geometric_rho, l.ratio, l.overlap_h
        );
        csv += &format!(
            "{:.6e},{planes:.2},{},{:.5e},{:.5e},{:.5e},{:.5e},{:.3}\n",
            st.time, l.count, l.median_rho, l.max_rho, l.geometric_rho, l.ratio, l.overlap_h
        );
        if planes > 0.0 {
            med.push((planes, l.median_rho));
            max.push((planes, l.max_rho));
            geo.push((planes, l.geometric_rho));
        }
    }
    let name = format!("colliding_layer_{tag}");
    std::fs::write(out.join(format!("{name}.csv")), csv).unwrap();
    let x1 = med.last().map_or(1.0, |p| p.0);
    let x0 = med.first().map_or(1.0, |p| p.0);
    let series = vec![
        Series {
            label: "SPH density, median of the inner layer".into(),
            points: med,
            color: PALETTE[0],
            line: true,
        },
        Series {
            label: "SPH density, largest in the layer".into(),
            points: max,
            color: PALETTE[1],
            line: true,
        },
        Series {
            label: "layer mass / the volume its particles span".into(),
            points: geo,
            color: PALETTE[3],
            line: true,
        },
        Series {
            label: format!("jump condition ((v+v_s)/c_s)^2 = {ratio:.4e}"),
            points: vec![(x0, ratio), (x1, ratio)],
            color: PALETTE[2],
            line: true,
        },
    ];
    loglog(
        &out.join(format!("{name}.png")),
        &format!("colliding flows, Mach {m}: layer density as it sweeps up the streams"),
        "stream planes swept per side",
        "density / stream density",
        &series,
    )
    .unwrap();
    println!("wrote examples/output/{name}.csv and .png");
}
