//! Column-density renders: against the analytic chord integral of a uniform sphere, against
//! Splash's own pixel map of the same dump, and the `sph plot render` command.
mod common;
use sph::render::column::column_density;
use std::path::Path;
use std::process::Command;

/// A uniform ball of lattice particles (radius 1, mass 1): Σ(R) = 2 ρ₀ √(1 − R²) to 2% where
/// R < 0.7 (the surface is smoothed over 2h = 0.1, which the chords further out cross at a
/// grazing angle; the lattice pattern alone is ~1%), and the map holds the mass to 1%.
#[test]
fn uniform_sphere_against_the_chord_integral() {
    let pts = sph::setup::sphere::lattice_ball(60_000);
    let n = pts.len();
    let m = vec![1.0 / n as f64; n];
    let rho0 = 3.0 / (4.0 * std::f64::consts::PI);
    let h = vec![1.2 * (m[0] / rho0).cbrt(); n];
    let px: Vec<f64> = pts.iter().map(|p| p[0]).collect();
    let py: Vec<f64> = pts.iter().map(|p| p[1]).collect();
    let (npix, w) = (100, 2.4);
    let d = w / npix as f64;
    let map = column_density(&px, &py, &m, &h, (-1.2, -1.2), (d, d), (npix, npix));
    let mass: f64 = map.data.iter().sum::<f64>() * d * d;
    assert!((mass - 1.0).abs() < 0.01, "map mass {mass}");
    let mut worst: f64 = 0.0;
    for iy in 0..npix {
        for ix in 0..npix {
            let (x, y) = (-1.2 + (ix as f64 + 0.5) * d, -1.2 + (iy as f64 + 0.5) * d);
            let r2 = x * x + y * y;
            if r2 < 0.49 {
                let want = 2.0 * rho0 * (1.0 - r2).sqrt();
                worst = worst.max((map.data[iy * npix + ix] / want - 1.0).abs());
            }
        }
    }
    assert!(worst < 0.02, "worst interior deviation {worst}");
}

/// Splash's own map of our dump (`splash --npix=128 -o ascii`) and ours on Splash's grid —
/// its x range from the .pix header over npix − 1 pixel widths, square pixels from the lower
/// left — agree within 5% per pixel where Σ is above 1% of its maximum (they agree to 1e-5
/// where the particles are larger than a pixel, as here).
#[test]
fn agrees_with_splash_pixel_map() {
    if Command::new("splash").arg("--version").output().is_err() {
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!("splash is missing under CI");
        }
        eprintln!("SKIP: splash not found (run scripts/test.sh to install it)");
        return;
    }
    let dir = common::scratch("render-splash");
    common::setup_scene(&dir, "cluster", "cl", &[("n_particles", "6000")]);
    std::fs::copy(dir.join("cl_00000.tmp"), dir.join("cl_00000")).unwrap();
    common::ok(
        Command::new("timeout")
            .args([
                "120",
                "splash",
                "-f",
                "phantom",
                "--codeunits",
                "--npix=128",
            ])
            .args([
                "-x", "1", "-y", "2", "-r", "6", "-dev", "/null", "-o", "ascii", "cl_00000",
            ])
            .current_dir(&dir)
            .stdin(std::process::Stdio::null()),
    );
    let pix = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|e| e == "pix"))
        .expect("splash wrote no .pix file");
    let (xr, yr, (nx, ny), vals) = read_pix(&pix);
    assert_eq!(vals.len(), nx * ny);
    let st = sph::io::snapshot::read_state(&dir.join("cl_00000")).unwrap();
    let p = &st.parts;
    let px: Vec<f64> = p.pos.iter().map(|r| r[0]).collect();
    let py: Vec<f64> = p.pos.iter().map(|r| r[1]).collect();
    let m: Vec<f64> = (0..p.len()).map(|i| p.mass(i)).collect();
    let d = (xr.1 - xr.0) / (nx - 1) as f64;
    let map = column_density(&px, &py, &m, &p.h, (xr.0, yr.0), (d, d), (nx, ny));
    let smax = vals.iter().cloned().fold(0.0, f64::max);
    let mut compared = 0;
    for (k, (&ours, &theirs)) in map.data.iter().zip(&vals).enumerate() {
        if theirs > 0.01 * smax {
            let e = ours / theirs - 1.0;
            assert!(e.abs() < 0.05, "pixel {k}: ours {ours} splash {theirs}");
            compared += 1;
        }
    }
    assert!(compared > 5000, "{compared}");
}

/// (x range, y range, (nx, ny), values) of a Splash .pix file (linear or log10 values).
type Pix = ((f64, f64), (f64, f64), (usize, usize), Vec<f64>);
fn read_pix(path: &Path) -> Pix {
    let text = std::fs::read_to_string(path).unwrap();
    let range = |key: &str| {
        let l = text.lines().find(|l| l.starts_with(key)).unwrap();
        let v: Vec<f64> = l
            .split('=')
            .skip(1)
            .map(|s| s.split_whitespace().next().unwrap().parse().unwrap())
            .collect();
        (v[0], v[1])
    };
    let log = text.contains("# log ");
    // the last header line is "# nx ny"
    let dims: Vec<usize> = text
        .lines()
        .rfind(|l| l.starts_with('#'))
        .unwrap()
        .trim_start_matches('#')
        .split_whitespace()
        .map(|s| s.parse().unwrap())
        .collect();
    let vals = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .flat_map(|l| l.split_whitespace().map(|s| s.parse::<f64>().unwrap()))
        .map(|v| {
            if log {
                if v < -600.0 { 0.0 } else { 10f64.powf(v) }
            } else {
                v
            }
        })
        .collect();
    (
        range("# x axis"),
        range("# y axis"),
        (dims[0], dims[1]),
        vals,
    )
}

/// The command: frames of two dumps with a sink and arrows, each PNG sized and not blank, the
/// CSV the map; bad options refused in one line.
#[test]
fn render_command_frames() {
    let Some(r) = common::reference_dir() else {
        return;
    };
    let dir = common::scratch("render-cli");
    let so = common::ok(
        common::sph()
            .args(["plot", "render"])
            .arg(r.join("r2sphere_n30k_dump00000_t0"))
            .arg(r.join("r2sphere_n30k_dump00008_sink"))
            .args([
                "--npix",
                "128",
                "--width",
                "3000",
                "--vectors",
                "--proj",
                "xz",
                "--out",
            ])
            .arg(dir.join("f")),
    );
    assert!(so.contains("on 128^2 pixels"), "{so}");
    for k in 0..2 {
        common::assert_figure(&dir.join(format!("f_{k:04}.png")), 900, 760);
        let csv = std::fs::read_to_string(dir.join(format!("f_{k:04}.csv"))).unwrap();
        let rows: Vec<&str> = csv.lines().filter(|l| !l.starts_with('#')).collect();
        assert_eq!(rows.len(), 128);
        assert_eq!(rows[0].split(',').count(), 128);
    }
    let bad = Command::new(env!("CARGO_BIN_EXE_sph"))
        .args(["plot", "render", "--proj", "xw"])
        .arg(r.join("r2sphere_n30k_dump00000_t0"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && err.contains("--proj must be xy, xz or yz"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}
