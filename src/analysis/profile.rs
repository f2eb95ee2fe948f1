//! Spherically averaged density profiles ρ(r): the mass of gas in logarithmic shells about a
//! centre divided by the shell volume, ρ_k = Σ m / (4π/3 (r_{k+1}³ − r_k³)). The centre is the
//! most massive sink when there is one (the protostar), else the densest particle
//! (ρ = m (h_fact/h)³, as Phantom).

use crate::error::{Error, Result};
use crate::particles::V3;
use crate::plot::{PALETTE, Series, loglog};
use crate::state::State;
use std::path::{Path, PathBuf};

/// The centre of the profile and what it is.
pub fn centre(st: &State) -> (V3, &'static str) {
    if let Some(s) = st
        .sinks
        .iter()
        .filter(|s| s.mass > 0.0)
        .max_by(|a, b| a.mass.total_cmp(&b.mass))
    {
        return (s.pos, "most massive sink");
    }
    let p = &st.parts;
    let densest = (0..p.len()).filter(|&i| p.h[i] > 0.0).min_by(|&a, &b| {
        // the densest particle has the largest m/h³
        (p.mass(b) / p.h[b].powi(3)).total_cmp(&(p.mass(a) / p.h[a].powi(3)))
    });
    match densest {
        Some(i) => (p.pos[i], "densest particle"),
        None => (V3::zeros(), "origin"),
    }
}

/// (r_mid, ρ, particles) in `nbins` logarithmic shells from `rmin` to `rmax` (code units);
/// r_mid is the geometric mean of the shell's radii. Empty shells are left out.
pub fn profile(st: &State, c: &V3, rmin: f64, rmax: f64, nbins: usize) -> Vec<(f64, f64, usize)> {
    let p = &st.parts;
    let (lr0, lr1) = (rmin.ln(), rmax.ln());
    let dl = (lr1 - lr0) / nbins as f64;
    let mut mass = vec![0.0; nbins];
    let mut count = vec![0usize; nbins];
    for i in 0..p.len() {
        if p.h[i] <= 0.0 {
            continue;
        }
        let r = (p.pos[i] - c).norm();
        if r < rmin || r >= rmax {
            continue;
        }
        let k = (((r.ln() - lr0) / dl) as usize).min(nbins - 1);
        mass[k] += p.mass(i);
        count[k] += 1;
    }
    (0..nbins)
        .filter(|&k| count[k] > 0)
        .map(|k| {
            let (a, b) = (
                (lr0 + k as f64 * dl).exp(),
                (lr0 + (k + 1) as f64 * dl).exp(),
            );
            let vol = 4.0 / 3.0 * std::f64::consts::PI * (b.powi(3) - a.powi(3));
            ((a * b).sqrt(), mass[k] / vol, count[k])
        })
        .collect()
}

pub struct ProfileOpts {
    /// Radii in au (None: from the smallest h to the outermost particle).
    pub rmin: Option<f64>,
    pub rmax: Option<f64>,
    pub nbins: usize,
}

/// Profiles of several dumps on one plot: `<out>.csv` and `<out>.png`.
pub fn run(dumps: &[PathBuf], o: &ProfileOpts, out: &Path) -> Result<Vec<String>> {
    if dumps.is_empty() {
        return Err(Error::Input("plot profile: give at least one dump".into()));
    }
    let mut lines = Vec::new();
    let mut csv = String::from("dump,time_yr,r_au,rho_g_cm3,n_particles\n");
    let mut series = Vec::new();
    let mut all = Vec::new();
    for (k, d) in dumps.iter().enumerate() {
        let st = crate::io::snapshot::read_state(d)?;
        let au = crate::units::AU / st.units.udist;
        let ud = st.units.unit_density();
        let yr = st.units.utime / crate::units::YEAR;
        let (c, what) = centre(&st);
        let p = &st.parts;
        let live = (0..p.len()).filter(|&i| p.h[i] > 0.0);
        let hmin = live.clone().map(|i| p.h[i]).fold(f64::INFINITY, f64::min);
        let rout = live.map(|i| (p.pos[i] - c).norm()).fold(0.0, f64::max);
        if !hmin.is_finite() {
            return Err(Error::Input(format!("{}: no gas particles", d.display())));
        }
        let rmin = o.rmin.map_or(0.5 * hmin, |r| r * au);
        let rmax = o.rmax.map_or(rout * 1.0001, |r| r * au);
        if rmin.partial_cmp(&rmax) != Some(std::cmp::Ordering::Less) {
            return Err(Error::Input(format!(
                "plot profile: --rmin must be below --rmax (have {} and {} au)",
                rmin / au,
                rmax / au
            )));
        }
        let prof = profile(&st, &c, rmin, rmax, o.nbins);
        lines.push(format!(
            "{}: t = {:.4e} yr, centre = {what} at ({:.1}, {:.1}, {:.1}) au, {} shells from {:.3} to {:.1} au",
            d.display(),
            st.time * yr,
            c[0] / au,
            c[1] / au,
            c[2] / au,
            prof.len(),
            rmin / au,
            rmax / au
        ));
        for (r, rho, n) in &prof {
            csv += &format!(
                "{},{:e},{:e},{:e},{n}\n",
                d.display(),
                st.time * yr,
                r / au,
                rho * ud
            );
        }
        let pts: Vec<(f64, f64)> = prof.iter().map(|&(r, rho, _)| (r / au, rho * ud)).collect();
        all.extend(pts.iter().copied());
        series.push(Series {
            label: format!(
                "{} (t = {:.3} kyr)",
                d.file_name()
                    .map_or_else(String::new, |s| s.to_string_lossy().into()),
                st.time * yr / 1e3
            ),
            points: pts,
            color: PALETTE[k % PALETTE.len()],
            line: true,
        });
    }
    // guide lines r^-2 and r^-3/2 through the middle of the data
    if let Some(&(rm, rhom)) = all.get(all.len() / 2) {
        let (r0, r1) = all
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
        for (slope, label, color) in [
            (-2.0, "∝ r⁻²", (90, 90, 90)),
            (-1.5, "∝ r⁻³ᐟ²", (170, 170, 170)),
        ] {
            series.push(Series {
                label: label.into(),
                points: [r0, r1]
                    .iter()
                    .map(|&r| (r, rhom * (r / rm).powf(slope)))
                    .collect(),
                color,
                line: true,
            });
        }
    }
    let csv_path = out.with_extension("csv");
    let png_path = out.with_extension("png");
    crate::io::atomic::write(&csv_path, csv.as_bytes())?;
    loglog(
        &png_path,
        "spherically averaged density",
        "r [au]",
        "ρ [g/cm³]",
        &series,
    )?;
    lines.push(format!("wrote {}", csv_path.display()));
    lines.push(format!("wrote {}", png_path.display()));
    Ok(lines)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A uniform sphere of particles has the same density in every shell (to the Poisson
    /// noise of ≥ 1000 particles a shell).
    #[test]
    fn uniform_sphere_is_flat() {
        let (p, _) = crate::setup::sphere::random_uniform_sphere(50000, 7);
        let st = State::new(
            p,
            crate::boundary::Domain::open(),
            crate::units::Units::unity(),
            crate::eos::Eos::Isothermal { cs2: 1.0 },
            1.2,
        );
        let prof = profile(&st, &V3::zeros(), 0.3, 1.0, 4);
        let rho0 = 1.0 / (4.0 / 3.0 * std::f64::consts::PI);
        for (r, rho, n) in prof {
            assert!(
                (rho / rho0 - 1.0).abs() < 0.1,
                "r = {r}: {rho} vs {rho0} ({n})"
            );
        }
    }
}
