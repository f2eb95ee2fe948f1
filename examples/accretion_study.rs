//! Error against resolution and run time for the main job's accretion rate:
//!
//!   shu: the `shu` scene (equilibrium SIS + 2e-3 Msun seed), Ṁ in 2-kyr windows from 2 to
//!        20 kyr against Shu's 0.975 c_s³/G;
//!   lab: the `r2sphere` scene (barotropic, no rotation) to 10.45 kyr, the sink mass and the
//!        median Ṁ in 1-kyr windows from 1 to 9 kyr after formation against Phantom's run
//!        (0.11561 Msun, 1.205e-5 Msun/yr at N = 32 799; ../shared/reference/phantom/README.md).
//!
//! Writes examples/output/<mode>_rates.csv (every window), <mode>_summary.csv (per N: steps,
//! wall time, formation time, final mass, rate and its error) and <mode>_rates.png (Ṁ over
//! c_s³/G against time, one series per N). Rows for other N already in the CSVs are kept, so
//! resolutions can be added one run at a time. A run directory <mode>_N<N>/ that already holds
//! c01.sink and run.txt ("steps wall_s npart") is analysed again, not rerun.
//! With `ind` after the mode the runs use individual timesteps (`ind_timesteps = T`) and write
//! <mode>_ind_*; `sinkfile PATH` analyses one lab run's sink file (e.g. a run from Phantom's
//! own dump) as the lab mode does.
//! By hand, not in CI (minutes to an hour):
//!
//!     cargo run --release --example accretion_study -- shu 8000 16000 30000
//!     cargo run --release --example accretion_study -- lab 8000 16000 30000
//!     cargo run --release --example accretion_study -- lab ind 8000 16000 30000

use sph::analysis::accretion::{mass_history, shu_rate, windowed_rates};
use sph::plot::{Series, linear};
use sph::units::{AU, SOLARM, Units, YEAR};
use std::path::Path;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// Set up and run one resolution in `dir`; returns (steps, wall seconds, particles).
fn run_one(
    dir: &Path,
    scene: &str,
    over: &[(&str, &str)],
    n: usize,
    ind: bool,
) -> (u64, f64, usize) {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    let nstr = n.to_string();
    let mut o = over.to_vec();
    o.push(("n_particles", &nstr));
    let f = sph::setup::setup_with_overrides(scene, &dir.join("c"), &o).unwrap();
    if ind {
        let mut t = std::fs::read_to_string(&f.infile).unwrap();
        t += "\n       ind_timesteps =           T    ! individual timesteps\n";
        std::fs::write(&f.infile, t).unwrap();
    }
    let npart = sph::io::snapshot::read_state(&f.dump).unwrap().parts.len();
    let opts = sph::simulation::RunOptions { quiet: true };
    let s = sph::simulation::run(&f.infile, &opts).unwrap();
    std::fs::write(
        dir.join("run.txt"),
        format!("{} {} {npart}\n", s.steps, s.wall),
    )
    .unwrap();
    // the split per pass, for the README's table
    std::fs::write(dir.join("timing.txt"), &s.timing).unwrap();
    (s.steps, s.wall, npart)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mode = args
        .first()
        .map(String::as_str)
        .unwrap_or("shu")
        .to_string();
    if mode == "sinkfile" {
        sinkfile(Path::new(args.get(1).expect("sinkfile PATH")));
        return;
    }
    let ind = args.get(1).is_some_and(|a| a == "ind");
    let ns: Vec<usize> = args[1.min(args.len())..]
        .iter()
        .filter_map(|s| s.parse().ok())
        .collect();
    let ns = if ns.is_empty() {
        vec![8000, 16000, 30000]
    } else {
        ns
    };
    let (scene, over): (&str, Vec<(&str, &str)>) = match mode.as_str() {
        "shu" => ("shu", vec![]),
        "lab" => ("r2sphere", vec![("eos", "\"barotropic\"")]),
        m => panic!("mode must be shu or lab, not {m}"),
    };
    let units = Units::with_g_one(AU, SOLARM);
    let yr = units.utime / YEAR;
    let kyr = 1e3 / yr; // code units per kyr
    // c_s for T = 10 K, μ = 2.381
    let cs2 = sph::units::cs2_code(10.0, 2.381, &units);
    let shu = shu_rate(cs2.sqrt(), 1.0) / yr; // Msun/yr
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/output");
    std::fs::create_dir_all(&out).unwrap();
    // keep the rows of other resolutions
    let keep = |file: &str, header: &str| -> String {
        let mut s = format!("{header}\n");
        if let Ok(old) = std::fs::read_to_string(out.join(file)) {
            for l in old.lines().skip(1) {
                let n: usize = l
                    .split(',')
                    .next()
                    .and_then(|x| x.parse().ok())
                    .unwrap_or(0);
                if !ns.contains(&n) {
                    s += &format!("{l}\n");
                }
            }
        }
        s
    };
    let tag = if ind {
        format!("{mode}_ind")
    } else {
        mode.clone()
    };
    let mut rates_csv = keep(
        &format!("{tag}_rates.csv"),
        "N,t0_kyr,t1_kyr,mdot_msun_per_yr,mdot_over_shu",
    );
    let mut summary = keep(
        &format!("{tag}_summary.csv"),
        "N,npart,steps,wall_s,t_form_kyr,m_sink_end_msun,rate_msun_per_yr,rate_over_shu,reference,rel_error",
    );
    let colors = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
    ];
    for &n in &ns {
        let dir = out.join(format!("{tag}_N{n}"));
        let done = std::fs::read_to_string(dir.join("run.txt")).ok();
        let (steps, wall, npart) = if let Some(d) = done.filter(|_| dir.join("c01.sink").exists()) {
            let v: Vec<f64> = d
                .split_whitespace()
                .filter_map(|x| x.parse().ok())
                .collect();
            (v[0] as u64, v[1], v[2] as usize)
        } else {
            run_one(&dir, scene, &over, n, ind)
        };
        let rows = sph::io::sinkfile::read(&dir.join("c01.sink")).unwrap_or_default();
        let (t, m) = mass_history(&rows, 0);
        let t_form = t.first().copied().unwrap_or(f64::NAN);
        let m_end = m.last().copied().unwrap_or(0.0);
        let (start, w, lo, hi) = match mode.as_str() {
            "shu" => (0.0, 2.0 * kyr, 2.0 * kyr, 20.0 * kyr),
            _ => (t_form, kyr, t_form + kyr, t_form + 9.0 * kyr),
        };
        let r = windowed_rates(&t, &m, start, w);
        let mut sel = Vec::new();
        for &(t0, t1, rate) in &r {
            let mdot = rate / yr;
            rates_csv += &format!(
                "{n},{:.4},{:.4},{mdot:.6e},{:.5}\n",
                t0 / kyr,
                t1 / kyr,
                mdot / shu
            );
            if t0 >= lo - 1e-9 && t1 <= hi + 1e-9 {
                sel.push(mdot);
            }
        }
        let rate = median(sel);
        let (reference, err) = match mode.as_str() {
            "shu" => (shu, rate / shu - 1.0),
            _ => (1.205e-5, rate / 1.205e-5 - 1.0),
        };
        summary += &format!(
            "{n},{npart},{},{:.1},{:.4},{m_end:.6e},{rate:.6e},{:.4},{reference:.4e},{err:+.4}\n",
            steps,
            wall,
            t_form / kyr,
            rate / shu
        );
        println!(
            "{mode} N = {npart}: {} steps, {:.1} s; sink formed at {:.3} kyr, {m_end:.5} Msun at the end; \
             median rate {rate:.4e} Msun/yr = {:.3} x Shu ({err:+.3} vs reference){}",
            steps,
            wall,
            t_form / kyr,
            rate / shu,
            if mode == "lab" {
                format!(
                    ", final mass {:+.3} vs Phantom's 0.11561",
                    m_end / 0.11561 - 1.0
                )
            } else {
                String::new()
            }
        );
        std::fs::write(out.join(format!("{tag}_rates.csv")), &rates_csv).unwrap();
        std::fs::write(out.join(format!("{tag}_summary.csv")), &summary).unwrap();
    }
    // one series per resolution, from the merged table
    let mut by_n: Vec<(usize, Vec<(f64, f64)>)> = Vec::new();
    for l in rates_csv.lines().skip(1) {
        let v: Vec<f64> = l.split(',').filter_map(|x| x.parse().ok()).collect();
        let n = v[0] as usize;
        let p = (0.5 * (v[1] + v[2]), v[4]);
        match by_n.iter_mut().find(|(m, _)| *m == n) {
            Some((_, pts)) => pts.push(p),
            None => by_n.push((n, vec![p])),
        }
    }
    by_n.sort_by_key(|x| x.0);
    let series: Vec<Series> = by_n
        .into_iter()
        .enumerate()
        .map(|(k, (n, points))| Series {
            label: format!("N = {n} (requested)"),
            points,
            color: colors[k % colors.len()],
            line: true,
        })
        .collect();
    let title = match mode.as_str() {
        "shu" => "SIS + seed sink: accretion rate / (0.975 cs^3/G)",
        _ => "r2sphere (2 Msun, barotropic): accretion rate / (0.975 cs^3/G)",
    };
    let title = if ind {
        format!("{title} (individual timesteps)")
    } else {
        title.to_string()
    };
    linear(
        &out.join(format!("{tag}_rates.png")),
        &title,
        "t [kyr]",
        "dM/dt / (0.975 cs^3/G)",
        &series,
    )
    .unwrap();
}

/// One lab run's sink file: formation time, final mass, median Ṁ in 1-kyr windows 1–9 kyr
/// after formation, against Phantom's.
fn sinkfile(path: &Path) {
    let units = Units::with_g_one(AU, SOLARM);
    let yr = units.utime / YEAR;
    let kyr = 1e3 / yr;
    let rows = sph::io::sinkfile::read(path).unwrap();
    let (t, m) = mass_history(&rows, 0);
    let t_form = t[0];
    let r = windowed_rates(&t, &m, t_form, kyr);
    let sel: Vec<f64> = r
        .iter()
        .filter(|&&(t0, t1, _)| t0 >= t_form + kyr - 1e-9 && t1 <= t_form + 9.0 * kyr + 1e-9)
        .map(|&(_, _, rate)| rate / yr)
        .collect();
    let rate = median(sel);
    let m_end = *m.last().unwrap();
    println!(
        "{}: sink formed at t = {t_form:.2} ({:.4} kyr) with {:.4e} Msun; {m_end:.6} Msun at the end \
         ({:+.4} vs Phantom's 0.11561); median rate {rate:.4e} Msun/yr ({:+.4} vs Phantom's 1.205e-5)",
        path.display(),
        t_form / kyr,
        m[0],
        m_end / 0.11561 - 1.0,
        rate / 1.205e-5 - 1.0
    );
}
