//! `sph plot`: the figures and their numbers, on Phantom's own files (skipped without the
//! reference directory, failed under CI) and on ours.
mod common;
use common::{ok, sph};

/// A number following `key` in `text`.
fn number_after(text: &str, key: &str) -> f64 {
    let i = text
        .find(key)
        .unwrap_or_else(|| panic!("'{key}' not in: {text}"))
        + key.len();
    text[i..]
        .split(|c: char| c.is_whitespace() || c == '(' || c == ';')
        .find(|s| !s.is_empty())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no number after '{key}' in: {text}"))
}

/// Phantom's lab run: the rate from its own .sink file is the README's ≈ 1.2e-5 Msun/yr
/// (median of 1-kyr windows 1.1975e-5, mean 1.2101e-5 in accretion_n30k.txt), with Shu's
/// 1.5124e-6 from the dump's c_s.
#[test]
fn sinks_from_phantoms_sink_file() {
    let Some(r) = common::reference_dir() else {
        return;
    };
    let dir = common::scratch("plot-sinks");
    let out = dir.join("lab");
    let so = ok(sph()
        .args(["plot", "sinks"])
        .arg(r.join("r2sphere_n30k.sink"))
        .arg("--dump")
        .arg(r.join("r2sphere_n30k_dump00000_t0"))
        .arg("--out")
        .arg(&out));
    let shu = number_after(&so, "Shu 0.975 c_s^3/G =");
    assert!((shu / 1.5124e-6 - 1.0).abs() < 2e-3, "{so}");
    let median = number_after(&so, "windows of 1000 yr");
    let mean = number_after(&so, "mean dM/dt");
    assert!((median / 1.1975e-5 - 1.0).abs() < 0.03, "{so}");
    assert!((mean / 1.2101e-5 - 1.0).abs() < 0.02, "{so}");
    assert!(
        (number_after(&so, "formed t =") / 1490.1 - 1.0).abs() < 2e-3,
        "{so}"
    );
    let csv = std::fs::read_to_string(dir.join("lab.csv")).unwrap();
    assert!(csv.lines().count() >= 9, "{csv}");
    common::assert_figure(&dir.join("lab_mass.png"), 900, 650);
    common::assert_figure(&dir.join("lab_rate.png"), 900, 650);
    // a window longer than the sink's life: masses only, said so
    let so = ok(sph()
        .args(["plot", "sinks"])
        .arg(r.join("r2sphere_n30k.sink"))
        .args(["--window", "1e6", "--out"])
        .arg(dir.join("long")));
    assert!(so.contains("no rate plot"), "{so}");
}

/// .ev columns by name, from Phantom's file; a wrong name lists the columns in one line.
#[test]
fn ev_columns_from_phantoms_ev() {
    let Some(r) = common::reference_dir() else {
        return;
    };
    let dir = common::scratch("plot-ev");
    ok(sph()
        .args(["plot", "ev"])
        .arg(r.join("r2sphere_n30k.ev"))
        .args(["--y", "etot,ekin,epot", "--out"])
        .arg(dir.join("e")));
    let csv = std::fs::read_to_string(dir.join("e.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "time,etot,ekin,epot");
    assert_eq!(lines.len(), 52); // 51 rows + header
    let first: Vec<f64> = lines[1].split(',').map(|x| x.parse().unwrap()).collect();
    assert!((first[1] / -3.2454868827e-4 - 1.0).abs() < 1e-9);
    common::assert_figure(&dir.join("e.png"), 900, 650);
    let out = sph()
        .args(["plot", "ev"])
        .arg(r.join("r2sphere_n30k.ev"))
        .args(["--y", "nosuch"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("no column 'nosuch'") && err.contains("etot"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

/// Jeans mass with the barotropic law of Phantom's .in: the numbers in the CSV follow
/// 5.46 (kT/Gμm_u)^{3/2} ρ^{-1/2}, and the barotropic curve departs above rhocrit1 = 1e-13.
#[test]
fn jeans_mass_isothermal_and_barotropic() {
    let Some(r) = common::reference_dir() else {
        return;
    };
    let dir = common::scratch("plot-jeans");
    let so = ok(sph()
        .args(["plot", "jeans", "--in"])
        .arg(r.join("r2sphere_n30k_after_run.in"))
        .arg("--out")
        .arg(dir.join("j")));
    assert!(so.contains("wrote"), "{so}");
    let csv = std::fs::read_to_string(dir.join("j.csv")).unwrap();
    let (kb, g, amu, msun): (f64, f64, f64, f64) =
        (1.38066e-16, 6.672041e-8, 1.660538782e-24, 1.9891e33);
    let c = 5.46 * (kb * 10.0 / (g * 2.381 * amu)).powf(1.5) / msun;
    let mut departed = false;
    for l in csv.lines().skip(1) {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        assert!((v[1] / (c / v[0].sqrt()) - 1.0).abs() < 1e-9, "{l}");
        if v[0] < 0.99e-13 {
            assert!((v[2] / v[1] - 1.0).abs() < 1e-12, "{l}");
        } else if v[0] > 1e-12 {
            assert!(v[2] > 1.5 * v[1], "{l}");
            departed = true;
        }
    }
    assert!(departed);
    common::assert_figure(&dir.join("j.png"), 900, 650);
}

/// Density profile of Phantom's r2sphere initial dump: ρ ∝ r⁻² outside the core, and the
/// shells hold the cloud's mass (2 Msun).
#[test]
fn profile_of_phantoms_r2sphere() {
    let Some(r) = common::reference_dir() else {
        return;
    };
    let dir = common::scratch("plot-profile");
    let so = ok(sph()
        .args(["plot", "profile"])
        .arg(r.join("r2sphere_n30k_dump00000_t0"))
        .arg(r.join("r2sphere_n30k_dump00008_sink"))
        .args(["--nbins", "25", "--out"])
        .arg(dir.join("p")));
    assert!(so.contains("centre = most massive sink"), "{so}");
    let csv = std::fs::read_to_string(dir.join("p.csv")).unwrap();
    let rows: Vec<(String, f64, f64, f64)> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            (
                v[0].to_string(),
                v[2].parse().unwrap(),
                v[3].parse().unwrap(),
                v[4].parse().unwrap(),
            )
        })
        .collect();
    let t0: Vec<&(String, f64, f64, f64)> = rows.iter().filter(|r| r.0.ends_with("t0")).collect();
    // log-log slope between 1000 and 7000 au
    let pick = |lo: f64, hi: f64| {
        let s: Vec<_> = t0.iter().filter(|r| r.1 > lo && r.1 < hi).collect();
        let n = s.len() as f64;
        let (mx, my) = (
            s.iter().map(|r| r.1.ln()).sum::<f64>() / n,
            s.iter().map(|r| r.2.ln()).sum::<f64>() / n,
        );
        let sxy: f64 = s.iter().map(|r| (r.1.ln() - mx) * (r.2.ln() - my)).sum();
        let sxx: f64 = s.iter().map(|r| (r.1.ln() - mx).powi(2)).sum();
        sxy / sxx
    };
    let slope = pick(1000.0, 7000.0);
    assert!((slope + 2.0).abs() < 0.2, "slope {slope}");
    // Σ ρ V over the shells is the mass inside the range: shells are logarithmic, 25 of them
    // from the radii the command prints, and r is each shell's geometric midpoint
    let line = so.lines().next().unwrap();
    let (r0, r1) = (
        number_after(line, "shells from"),
        number_after(line, " to "),
    );
    let dl = (r1 / r0).ln() / 25.0;
    let shell = |r: f64| {
        4.0 / 3.0 * std::f64::consts::PI * r.powi(3) * ((1.5 * dl).exp() - (-1.5 * dl).exp())
    };
    let au = 1.496e13_f64;
    let mass: f64 = t0
        .iter()
        .map(|r| r.2 * shell(r.1) * au.powi(3))
        .sum::<f64>()
        / 1.9891e33;
    let count: f64 = t0.iter().map(|r| r.3).sum();
    assert!(count > 0.99 * 32799.0, "{count}");
    // (to the 4–5 digits the radii are printed with)
    assert!(
        (mass / (2.0 * count / 32799.0) - 1.0).abs() < 1e-3,
        "{mass} Msun"
    );
    common::assert_figure(&dir.join("p.png"), 900, 650);
}

/// Our own run's sink file with `plot sinks` and our .ev with `plot ev` (the small r2sphere
/// collapse that forms a sink): the figures exist and the rate is positive.
#[test]
fn plots_of_our_files() {
    let dir = common::scratch("plot-ours");
    let infile = common::setup_scene(
        &dir,
        "shu",
        "s",
        &[("n_particles", "3000"), ("tmax_tff", "0.02")],
    );
    sph::simulation::run(&infile, &common::quiet()).unwrap();
    let so = ok(sph()
        .args(["plot", "sinks"])
        .arg(dir.join("s01.sink"))
        .args(["--window", "200", "--dump"])
        .arg(dir.join("s_00000.tmp")));
    let mean = number_after(&so, "mean dM/dt");
    assert!(mean > 0.0, "{so}");
    common::assert_figure(&dir.join("s01_sinks_mass.png"), 900, 650);
    ok(sph()
        .args(["plot", "ev"])
        .arg(dir.join("s01.ev"))
        .args(["--y", "ekin,epot"]));
    common::assert_figure(&dir.join("s01_ev.png"), 900, 650);
}

/// The lab's first task on the default (isothermal) `.in`: `sph plot jeans --in iso.in` draws
/// the isothermal curve, says the barotropic one needs ieos = 8, and exits 0.
#[test]
fn jeans_mass_from_an_isothermal_in() {
    let dir = common::scratch("plot-jeans-iso");
    let inp = common::setup_scene(&dir, "r2sphere", "iso", &[("n_particles", "500")]);
    let so = ok(sph()
        .args(["plot", "jeans", "--in"])
        .arg(&inp)
        .arg("--out")
        .arg(dir.join("j")));
    assert!(so.contains("ieos = 1") && so.contains("ieos = 8"), "{so}");
    let csv = std::fs::read_to_string(dir.join("j.csv")).unwrap();
    let row: Vec<f64> = csv
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(row[1] > 0.0 && row[2].is_nan(), "{row:?}");
    common::assert_figure(&dir.join("j.png"), 900, 650);
}

/// `sph plot imf` on a sink file of 300 sinks drawn from Chabrier's system IMF (two output
/// times: the masses are each sink's last), pooled with Phantom's dump 8 (one sink of 0.11567
/// Msun): every object binned once, the peak back at Chabrier's 0.22 Msun within its error, the
/// slope above 1 Msun at −1.3 within its error, and the figure drawn.
#[test]
fn imf_of_a_sink_file_recovers_the_drawn_imf() {
    use sph::analysis::imf::Imf;
    use sph::particles::{Sink, V3};
    let dir = common::scratch("plot-imf");
    let mut rng = sph::rng::XorShift(2003);
    let m = Imf::ChabrierSystem.sample(300, 0.01, 10.0, &mut rng);
    let n = m.len();
    let mut text = format!("{}\n", sph::io::ev::header(&sph::io::sinkfile::LABELS));
    for (t, f) in [(1.0, 0.5), (2.0, 1.0)] {
        for (k, &mk) in m.iter().enumerate() {
            let s = Sink {
                mass: f * mk,
                ..Default::default()
            };
            let l = sph::io::sinkfile::line(t, &s, V3::zeros(), V3::zeros(), Some((k + 1, n)));
            text += &format!("{l}\n");
        }
    }
    let file = dir.join("c01.sink");
    std::fs::write(&file, text).unwrap();
    let so = ok(sph()
        .args(["plot", "imf"])
        .arg(&file)
        .args(["--tail-from", "1", "--out"])
        .arg(dir.join("chab")));
    assert!(so.contains(&format!("{n} sinks")), "{so}");
    let peak = number_after(&so, "peak");
    let err = number_after(&so, "Msun ±");
    assert!(
        (peak / 0.22).log10().abs() <= 3.0 * err,
        "peak {peak} ± {err} dex against 0.22: {so}"
    );
    let gamma = number_after(&so, "Gamma =");
    let gerr = number_after(&so, &format!("Gamma = {gamma:.3} ±"));
    assert!((gamma + 1.3).abs() <= 3.0 * gerr, "{so}");
    let csv = std::fs::read_to_string(dir.join("chab.csv")).unwrap();
    let counted: usize = csv
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("m_lo"))
        .map(|l| l.split(',').nth(3).unwrap().parse::<usize>().unwrap())
        .sum();
    assert_eq!(counted, n);
    common::assert_figure(&dir.join("chab.png"), 900, 650);
    // the same sinks against the Jeans mass (the lab's §4.1): their median, and M_J where the
    // barotropic gas stops being isothermal (Phantom's rhocrit1 = 1e-14 g/cm³: 1.04e-2 Msun)
    let median = number_after(&so, "median mass");
    let so = ok(sph()
        .args(["plot", "jeans", "--barotropic", "--mark-sinks"])
        .arg(&file)
        .arg("--out")
        .arg(dir.join("jm")));
    assert!(so.contains(&format!("{n} sinks")), "{so}");
    let jm_median = number_after(&so, "Msun, median");
    assert!((jm_median / median - 1.0).abs() < 1e-3, "{so}");
    let mj = number_after(&so, "where M_J =");
    assert!((mj / 1.039e-2 - 1.0).abs() < 2e-3, "{so}");
    common::assert_figure(&dir.join("jm.png"), 900, 650);
    // pooled with a dump's sinks (Phantom's, where the reference files are)
    if let Some(r) = common::reference_dir() {
        let so = ok(sph()
            .args(["plot", "imf"])
            .arg(&file)
            .arg(r.join("r2sphere_n30k_dump00008_sink"))
            .arg("--out")
            .arg(dir.join("pooled")));
        assert!(
            so.contains(&format!("{} sinks from 2 file(s)", n + 1)),
            "{so}"
        );
    }
    // neither a dump nor a sink file: one line naming the file
    let bad = dir.join("not_sinks.txt");
    std::fs::write(&bad, "hello\n").unwrap();
    let out = sph().args(["plot", "imf"]).arg(&bad).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not_sinks.txt") && err.lines().count() == 1,
        "{err}"
    );
}

/// `sph plot sinks` on a run with many sinks (15, each M = M0 + Ṁ_k t from its own formation
/// time), beside another run (`--compare`, `--since-formation`): the total's rate is the sum of
/// the rates once all have formed, the other run's total is drawn and tabulated, and both
/// figures are drawn.
#[test]
fn sinks_of_a_many_sink_run_beside_another() {
    use sph::particles::{Sink, V3};
    let dir = common::scratch("plot-many-sinks");
    let header = format!("{}\n", sph::io::ev::header(&sph::io::sinkfile::LABELS));
    let n = 15;
    let mut text = header.clone();
    // code units au, Msun, G = 1: one year is 2π code units
    let yr =
        sph::units::Units::with_g_one(sph::units::AU, sph::units::SOLARM).utime / sph::units::YEAR;
    for step in 0..400 {
        let t = 100.0 * step as f64 / yr; // every 100 yr
        for k in 0..n {
            let born = 1000.0 * k as f64 / yr;
            if t < born {
                continue;
            }
            let s = Sink {
                mass: 0.01 + 1e-6 * (k + 1) as f64 * (t - born) * yr,
                ..Default::default()
            };
            text += &format!(
                "{}\n",
                sph::io::sinkfile::line(t, &s, V3::zeros(), V3::zeros(), Some((k + 1, n)))
            );
        }
    }
    let file = dir.join("cl01.sink");
    std::fs::write(&file, text).unwrap();
    let mut other = header;
    for step in 0..100 {
        let t = 100.0 * step as f64 / yr;
        let s = Sink {
            mass: 0.005 + 2e-6 * t * yr,
            ..Default::default()
        };
        other += &format!(
            "{}\n",
            sph::io::sinkfile::line(t, &s, V3::zeros(), V3::zeros(), Some((1, 1)))
        );
    }
    let lab = dir.join("lab01.sink");
    std::fs::write(&lab, other).unwrap();
    let so = ok(sph()
        .args(["plot", "sinks"])
        .arg(&file)
        .arg("--compare")
        .arg(&lab)
        .args(["--since-formation", "--window", "2000", "--out"])
        .arg(dir.join("many")));
    assert!(so.contains("sink 15:"), "{so}");
    assert!(
        so.contains("compared with") && so.contains("1 sinks"),
        "{so}"
    );
    let csv = std::fs::read_to_string(dir.join("many.csv")).unwrap();
    // after the last formation (14 000 yr) the total grows at Σ_k k·1e-6 = 1.2e-4 Msun/yr
    let sum: f64 = (1..=n).map(|k| 1e-6 * k as f64).sum();
    let late: Vec<f64> = csv
        .lines()
        .filter(|l| l.starts_with("total,"))
        .map(|l| {
            l.split(',')
                .map(|x| x.parse::<f64>().unwrap_or(f64::NAN))
                .collect::<Vec<_>>()
        })
        .filter(|v| v[1] >= 15000.0)
        .map(|v| v[3])
        .collect();
    assert!(!late.is_empty(), "{csv}");
    for r in &late {
        assert!((r / sum - 1.0).abs() < 1e-6, "total rate {r} against {sum}");
    }
    let cmp: Vec<f64> = csv
        .lines()
        .filter(|l| l.starts_with("compare,"))
        .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
        .collect();
    assert!(
        !cmp.is_empty() && cmp.iter().all(|r| (r / 2e-6 - 1.0).abs() < 1e-6),
        "{cmp:?}"
    );
    common::assert_figure(&dir.join("many_mass.png"), 900, 650);
    common::assert_figure(&dir.join("many_rate.png"), 900, 650);
}
