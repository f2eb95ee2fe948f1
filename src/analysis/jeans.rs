//! The Jeans mass against density, M_J = 5.46 (k T / (G μ m_u))^{3/2} ρ^{-1/2} (the form the
//! star-formation lab uses, c_s³ G^{-3/2} ρ^{-1/2} with the numerical factor of a uniform
//! sphere), for an isothermal gas at T and for the barotropic T(ρ) = T (P/ρ)/c_s² of Phantom's
//! ieos = 8 (thresholds and exponents from a .in file).

use crate::eos::Barotropic;
use crate::error::Result;
use crate::plot::{Series, loglog};
use crate::units::SOLARM;
#[cfg(test)]
use crate::units::{ATOMIC_MASS_UNIT, GG, KBOLTZ};
use std::path::Path;

pub use crate::astro::jeans_mass_cgs as jeans_mass;

/// Densities [g/cm³] of the marked regimes: molecular clouds (n ~ 10²–10⁴ cm⁻³) and
/// prestellar / protostellar cores (n ~ 10⁵–10⁷ cm⁻³), for μ = 2.381.
pub const CLOUDS: (f64, f64) = (4e-22, 4e-20);
pub const CORES: (f64, f64) = (4e-19, 4e-17);

/// What to draw.
pub struct JeansOpts {
    pub temperature: f64,
    pub mu: f64,
    /// Barotropic thresholds [g/cm³] and exponents (ieos = 8), if any.
    pub barotropic: Option<([f64; 4], [f64; 4])>,
    pub rho_min: f64,
    pub rho_max: f64,
    /// Sink masses [Msun] to mark (the lab's §4.1: the mass function's peak against M_J).
    pub sinks: Vec<f64>,
}

/// Rows (ρ [g/cm³], M_J isothermal [Msun], M_J barotropic [Msun] or NaN) on a log grid.
pub fn table(o: &JeansOpts, n: usize) -> Vec<(f64, f64, f64)> {
    let baro = o.barotropic.map(|(rc, g)| Barotropic::new(1.0, rc, g));
    (0..n)
        .map(|k| {
            let f = k as f64 / (n - 1) as f64;
            let rho = o.rho_min * (o.rho_max / o.rho_min).powf(f);
            let iso = jeans_mass(o.temperature, o.mu, rho) / SOLARM;
            let b = baro.as_ref().map_or(f64::NAN, |b| {
                // T(ρ) = T₀ (P/ρ)/c_s²: the barotropic law with c_s² = 1
                jeans_mass(o.temperature * b.ponrho_gamma(rho).0, o.mu, rho) / SOLARM
            });
            (rho, iso, b)
        })
        .collect()
}

/// Write `<out>.csv` and `<out>.png`; returns the lines to print.
pub fn run(o: &JeansOpts, out: &Path) -> Result<Vec<String>> {
    let rows = table(o, 161);
    let mut csv = String::from("rho_g_cm3,mjeans_isothermal_msun,mjeans_barotropic_msun\n");
    for (r, a, b) in &rows {
        csv += &format!("{r:e},{a:e},{b:e}\n");
    }
    let csv_path = out.with_extension("csv");
    let png_path = out.with_extension("png");
    crate::io::atomic::write(&csv_path, csv.as_bytes())?;
    let (mlo, mhi) = rows.iter().fold((f64::MAX, f64::MIN), |(lo, hi), r| {
        let v = [r.1, r.2];
        let lo = v
            .iter()
            .filter(|x| x.is_finite())
            .fold(lo, |a, &b| a.min(b));
        let hi = v
            .iter()
            .filter(|x| x.is_finite())
            .fold(hi, |a, &b| a.max(b));
        (lo, hi)
    });
    let band = |(a, b): (f64, f64), label: &str, color| -> [Series; 2] {
        [a, b].map(|x| Series {
            label: format!("{label} ({a:.0e}–{b:.0e} g/cm³)"),
            points: vec![(x, mlo), (x, mhi)],
            color,
            line: true,
        })
    };
    let mut series = vec![Series {
        label: format!("isothermal, T = {} K, μ = {}", o.temperature, o.mu),
        points: rows.iter().map(|r| (r.0, r.1)).collect(),
        color: (30, 30, 200),
        line: true,
    }];
    if o.barotropic.is_some() {
        series.push(Series {
            label: "barotropic T(ρ) (ieos = 8)".into(),
            points: rows.iter().map(|r| (r.0, r.2)).collect(),
            color: (200, 30, 30),
            line: true,
        });
    }
    let [c0, c1] = band(CLOUDS, "molecular clouds", (40, 150, 40));
    let [k0, k1] = band(CORES, "protostellar cores", (150, 90, 20));
    // one legend entry per band
    series.push(c0);
    series.push(Series {
        label: String::new(),
        ..c1
    });
    series.push(k0);
    series.push(Series {
        label: String::new(),
        ..k1
    });
    let mut notes = Vec::new();
    if let Some((rc, _)) = o.barotropic {
        // where the gas stops being isothermal: the barotropic law's first threshold
        let mj = jeans_mass(o.temperature, o.mu, rc[0]) / SOLARM;
        notes.push(format!(
            "the barotropic gas stops being isothermal at rhocrit1 = {:.3e} g/cm^3, where M_J = {mj:.3e} Msun",
            rc[0]
        ));
        series.push(Series {
            label: format!("rhocrit1: M_J = {mj:.2e} M☉"),
            points: vec![(rc[0], mlo), (rc[0], mhi)],
            color: (20, 20, 20),
            line: true,
        });
    }
    if !o.sinks.is_empty() {
        let (smin, smax) = o
            .sinks
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &m| (a.min(m), b.max(m)));
        let med = super::imf::median(&o.sinks);
        let across = |m: f64| vec![(o.rho_min, m), (o.rho_max, m)];
        let grey = (120, 120, 120);
        series.push(Series {
            label: format!("sinks: {:.2e}–{:.2e} M☉ ({})", smin, smax, o.sinks.len()),
            points: across(smin),
            color: grey,
            line: true,
        });
        series.push(Series {
            label: String::new(),
            points: across(smax),
            color: grey,
            line: true,
        });
        series.push(Series {
            label: format!("sinks' median {med:.2e} M☉"),
            points: across(med),
            color: (130, 30, 160),
            line: true,
        });
        // the density at which the isothermal M_J equals the median (M_J ∝ ρ^-1/2)
        let rho_med = 1e-20 * (jeans_mass(o.temperature, o.mu, 1e-20) / SOLARM / med).powi(2);
        notes.push(format!(
            "{} sinks, {smin:.3e} to {smax:.3e} Msun, median {med:.3e} Msun = the isothermal M_J at {rho_med:.3e} g/cm^3",
            o.sinks.len()
        ));
    }
    loglog(
        &png_path,
        "Jeans mass M_J = 5.46 (kT/Gμm_u)^3/2 ρ^-1/2",
        "density ρ [g/cm³]",
        "Jeans mass [M☉]",
        &series,
    )?;
    Ok([format!(
        "M_J at T = {} K, mu = {}: {:.3e} Msun at 1e-20 g/cm^3, {:.3e} Msun at 1e-13 g/cm^3",
        o.temperature,
        o.mu,
        jeans_mass(o.temperature, o.mu, 1e-20) / SOLARM,
        jeans_mass(o.temperature, o.mu, 1e-13) / SOLARM
    )]
    .into_iter()
    .chain(notes)
    .chain([
        format!("wrote {}", csv_path.display()),
        format!("wrote {}", png_path.display()),
    ])
    .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// M_J ∝ T^{3/2} ρ^{-1/2}, and the value at the lab cloud's mean density (2.585e-19
    /// g/cm³, 10 K, c_s = 0.187 km/s): about 2 Msun, the cloud's own mass.
    #[test]
    fn scalings_and_a_value() {
        let m = jeans_mass(10.0, 2.381, 2.585e-19) / SOLARM;
        let cs2 = KBOLTZ * 10.0 / (2.381 * ATOMIC_MASS_UNIT);
        let want = 5.46 * (cs2 / GG).powf(1.5) / 2.585e-19f64.sqrt() / SOLARM;
        assert!((m / want - 1.0).abs() < 1e-12);
        assert!((m - 2.04).abs() < 0.01, "{m}");
        let r = jeans_mass(40.0, 2.381, 1e-18) / jeans_mass(10.0, 2.381, 1e-18);
        assert!((r - 8.0).abs() < 1e-9);
        let r = jeans_mass(10.0, 2.381, 4e-18) / jeans_mass(10.0, 2.381, 1e-18);
        assert!((r - 0.5).abs() < 1e-12);
        // barotropic: equal below the first threshold, larger above it
        let o = JeansOpts {
            temperature: 10.0,
            mu: 2.381,
            barotropic: Some(([1e-14, 1e-10, 1e-3, 1e-1], [1.4, 1.1, 5.0 / 3.0, 1.1])),
            rho_min: 1e-20,
            rho_max: 1e-8,
            sinks: Vec::new(),
        };
        let t = table(&o, 13);
        assert!((t[0].2 / t[0].1 - 1.0).abs() < 1e-12);
        assert!(t[12].2 > 10.0 * t[12].1);
    }
}
