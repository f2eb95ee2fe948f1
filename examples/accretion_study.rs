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
//! c_s³/G against time, one series per N). By hand, not in CI (minutes to an hour):
//!
//!     cargo run --release --example accretion_study -- shu 8000 16000 30000
//!     cargo run --release --example accretion_study -- lab 8000 16000 30000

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

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mode = args
        .first()
        .map(String::as_str)
        .unwrap_or("shu")
        .to_string();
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
    let cs2 = sph::simulation::cs2_code(10.0, 2.381, &units);
    let shu = shu_rate(cs2.sqrt(), 1.0) / yr; // Msun/yr
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/output");
    std::fs::create_dir_all(&out).unwrap();
    let mut rates_csv = String::from("N,t0_kyr,t1_kyr,mdot_msun_per_yr,mdot_over_shu\n");
    let mut summary = String::from(
        "N,npart,steps,wall_s,t_form_kyr,m_sink_end_msun,rate_msun_per_yr,rate_over_shu,reference,rel_error\n",
    );
    let mut series = Vec::new();
    let colors = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
    ];
    for (k, &n) in ns.iter().enumerate() {
        let dir = out.join(format!("{mode}_N{n}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let sc = sph::setup::find(scene).unwrap();
        let nstr = n.to_string();
        let mut o = over.clone();
        o.push(("n_particles", &nstr));
        let mut text = String::new();
        for line in sc.template.lines() {
            let key = line.split('=').next().unwrap_or("").trim();
            match o.iter().find(|(kk, _)| *kk == key) {
                Some((kk, v)) if !line.trim_start().starts_with('#') => {
                    text += &format!("{kk} = {v}\n")
                }
                _ => text += &format!("{line}\n"),
            }
        }
        std::fs::write(dir.join("c.setup"), text).unwrap();
        let f = sph::setup::run_setup(scene, &dir.join("c")).unwrap();
        let npart = sph::io::snapshot::read_state(&f.dump).unwrap().parts.len();
        let opts = sph::simulation::RunOptions { quiet: true };
        let s = sph::simulation::run(&f.infile, &opts).unwrap();
        let rows = sph::sinks::output::read(&dir.join("c01.sink")).unwrap_or_default();
        let (t, m) = mass_history(&rows, 0);
        let t_form = t.first().copied().unwrap_or(f64::NAN);
        let m_end = m.last().copied().unwrap_or(0.0);
        let (start, w, lo, hi) = match mode.as_str() {
            "shu" => (0.0, 2.0 * kyr, 2.0 * kyr, 20.0 * kyr),
            _ => (t_form, kyr, t_form + kyr, t_form + 9.0 * kyr),
        };
        let r = windowed_rates(&t, &m, start, w);
        let mut pts = Vec::new();
        let mut sel = Vec::new();
        for &(t0, t1, rate) in &r {
            let mdot = rate / yr;
            rates_csv += &format!(
                "{n},{:.4},{:.4},{mdot:.6e},{:.5}\n",
                t0 / kyr,
                t1 / kyr,
                mdot / shu
            );
            pts.push((0.5 * (t0 + t1) / kyr, mdot / shu));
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
            s.steps,
            s.wall,
            t_form / kyr,
            rate / shu
        );
        println!(
            "{mode} N = {npart}: {} steps, {:.1} s; sink formed at {:.3} kyr, {m_end:.5} Msun at the end; \
             median rate {rate:.4e} Msun/yr = {:.3} x Shu ({err:+.3} vs reference){}",
            s.steps,
            s.wall,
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
        series.push(Series {
            label: format!("N = {npart}"),
            points: pts,
            color: colors[k % colors.len()],
            line: true,
        });
        std::fs::write(out.join(format!("{mode}_rates.csv")), &rates_csv).unwrap();
        std::fs::write(out.join(format!("{mode}_summary.csv")), &summary).unwrap();
    }
    let title = match mode.as_str() {
        "shu" => "SIS + seed sink: accretion rate / (0.975 cs^3/G)",
        _ => "r2sphere (2 Msun, barotropic): accretion rate / (0.975 cs^3/G)",
    };
    linear(
        &out.join(format!("{mode}_rates.png")),
        title,
        "t [kyr]",
        "dM/dt / (0.975 cs^3/G)",
        &series,
    )
    .unwrap();
}
