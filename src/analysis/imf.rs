//! Sink mass functions against the stellar initial mass function (the lab's §4.1 and §4.4):
//! the sinks' masses binned as dN/dlog₁₀M with Poisson errors, the median, the peak (mode of a
//! kernel density estimate in log M, its error by bootstrap) and the high-mass slope Γ of
//! dN/dlog M ∝ M^Γ (maximum likelihood, Clauset, Shalizi & Newman 2009 eq. 3.1), against
//! Salpeter (1955), Kroupa (2001) and Chabrier (2003, single stars and systems), each
//! normalised to the number of objects over the binned range.

use crate::rng::XorShift;

/// The reference IMFs, as dN/dlog₁₀M up to a constant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Imf {
    /// dN/dM ∝ M^−2.35 (Salpeter 1955): Γ = −1.35 at every mass.
    Salpeter,
    /// dN/dM ∝ M^−α with α = 0.3, 1.3, 2.3 below 0.08, to 0.5 and above 0.5 M☉ (Kroupa 2001
    /// eq. 2), continuous.
    Kroupa,
    /// Chabrier (2003) eq. 17, single objects: log-normal about 0.079 M☉ with σ = 0.69 dex to
    /// 1 M☉, then M^−1.3 (joined continuously).
    ChabrierSingle,
    /// Chabrier (2003) eq. 18, systems: log-normal about 0.22 M☉ with σ = 0.57 dex to 1 M☉, then
    /// M^−1.3.
    ChabrierSystem,
}

pub const ALL: [Imf; 4] = [
    Imf::Salpeter,
    Imf::Kroupa,
    Imf::ChabrierSingle,
    Imf::ChabrierSystem,
];

impl Imf {
    pub fn name(self) -> &'static str {
        match self {
            Imf::Salpeter => "Salpeter 1955",
            Imf::Kroupa => "Kroupa 2001",
            Imf::ChabrierSingle => "Chabrier 2003 single",
            Imf::ChabrierSystem => "Chabrier 2003 system",
        }
    }

    /// Short name for CSV columns.
    pub fn key(self) -> &'static str {
        match self {
            Imf::Salpeter => "salpeter",
            Imf::Kroupa => "kroupa",
            Imf::ChabrierSingle => "chabrier_single",
            Imf::ChabrierSystem => "chabrier_system",
        }
    }

    /// dN/dlog₁₀M at M [M☉], up to a constant.
    pub fn dn_dlogm(self, m: f64) -> f64 {
        let lognormal = |mc: f64, sigma: f64| {
            let x = m.log10() - mc.log10();
            let at = |x: f64| (-x * x / (2.0 * sigma * sigma)).exp();
            if m <= 1.0 {
                at(x)
            } else {
                at(-mc.log10()) * m.powf(-1.3)
            }
        };
        match self {
            Imf::Salpeter => m.powf(-1.35),
            Imf::Kroupa => {
                if m < 0.08 {
                    m.powf(0.7) / 0.08
                } else if m < 0.5 {
                    m.powf(-0.3)
                } else {
                    0.5 * m.powf(-1.3)
                }
            }
            Imf::ChabrierSingle => lognormal(0.079, 0.69),
            Imf::ChabrierSystem => lognormal(0.22, 0.57),
        }
    }

    /// ∫ dN/dlog₁₀M dlog₁₀M from 10^lo to 10^hi (trapezoid on 2 000 intervals).
    pub fn integral(self, lo: f64, hi: f64) -> f64 {
        let n = 2000;
        let d = (hi - lo) / n as f64;
        (0..=n)
            .map(|k| {
                let w = if k == 0 || k == n { 0.5 } else { 1.0 };
                w * self.dn_dlogm(10f64.powf(lo + d * k as f64))
            })
            .sum::<f64>()
            * d
    }

    /// `n` masses drawn from this IMF between `m_lo` and `m_hi` [M☉] (inverse of its
    /// cumulative distribution in log M, tabulated on 4 000 intervals).
    pub fn sample(self, n: usize, m_lo: f64, m_hi: f64, rng: &mut XorShift) -> Vec<f64> {
        let k = 4000;
        let (lo, hi) = (m_lo.log10(), m_hi.log10());
        let d = (hi - lo) / k as f64;
        let x: Vec<f64> = (0..=k).map(|j| lo + d * j as f64).collect();
        let mut cdf = vec![0.0; k + 1];
        for j in 1..=k {
            let f0 = self.dn_dlogm(10f64.powf(x[j - 1]));
            let f1 = self.dn_dlogm(10f64.powf(x[j]));
            cdf[j] = cdf[j - 1] + 0.5 * (f0 + f1) * d;
        }
        let total = cdf[k];
        (0..n)
            .map(|_| {
                let u = rng.next_f64() * total;
                let j = cdf.partition_point(|&c| c < u).clamp(1, k);
                let w = (u - cdf[j - 1]) / (cdf[j] - cdf[j - 1]).max(f64::MIN_POSITIVE);
                10f64.powf(x[j - 1] + w * d)
            })
            .collect()
    }
}

/// Equal bins in log₁₀M over the sample (half a bin of margin each side), about √n of them
/// (3 to 25); a single object gets one bin 0.2 dex wide.
#[derive(Clone, Debug)]
pub struct Histogram {
    /// Bin edges, log₁₀(M/M☉).
    pub edges: Vec<f64>,
    pub counts: Vec<usize>,
}

impl Histogram {
    pub fn of(masses: &[f64]) -> Histogram {
        let logm: Vec<f64> = masses.iter().map(|m| m.log10()).collect();
        let (lo, hi) = logm
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let nb = ((masses.len() as f64).sqrt().round() as usize).clamp(3, 25);
        let (lo, hi, nb) = if hi - lo < 1e-6 {
            (lo - 0.1, hi + 0.1, 1)
        } else {
            // nb bins with the extreme masses half a bin inside the ends
            let w = (hi - lo) / (nb as f64 - 1.0);
            (lo - 0.5 * w, hi + 0.5 * w, nb)
        };
        let w = (hi - lo) / nb as f64;
        let edges: Vec<f64> = (0..=nb).map(|k| lo + w * k as f64).collect();
        let mut counts = vec![0; nb];
        for &x in &logm {
            let k = (((x - lo) / w) as usize).min(nb - 1);
            counts[k] += 1;
        }
        Histogram { edges, counts }
    }

    pub fn width(&self) -> f64 {
        self.edges[1] - self.edges[0]
    }

    /// Per bin: (bin centre [M☉], dN/dlog₁₀M, its Poisson error √n/Δ).
    pub fn points(&self) -> Vec<(f64, f64, f64)> {
        let w = self.width();
        self.counts
            .iter()
            .enumerate()
            .map(|(k, &c)| {
                let x = 10f64.powf(0.5 * (self.edges[k] + self.edges[k + 1]));
                (x, c as f64 / w, (c as f64).sqrt() / w)
            })
            .collect()
    }
}

/// What the mass function gives: median, peak, high-mass slope.
#[derive(Clone, Debug)]
pub struct Fit {
    pub n: usize,
    pub median: f64,
    /// Mode of dN/dlog M [M☉] and its bootstrap error [dex] (None below 3 objects).
    pub peak: Option<(f64, f64)>,
    /// Γ of dN/dlog M ∝ M^Γ above `tail_from`, its error, and how many objects it rests on
    /// (None below 5 of them).
    pub slope: Option<(f64, f64, usize)>,
    pub tail_from: f64,
}

/// The median of a sample.
pub fn median(masses: &[f64]) -> f64 {
    let mut v = masses.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Mode of a Gaussian kernel density estimate of log₁₀M (Silverman's bandwidth, 0.9 min(σ,
/// IQR/1.34) n^−1/5), on a grid of 512 points (the sample binned linearly onto it) refined by a
/// parabola through the highest three.
pub fn kde_mode(logm: &[f64]) -> f64 {
    let n = logm.len() as f64;
    let mean = logm.iter().sum::<f64>() / n;
    let sd = (logm.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
    let mut s = logm.to_vec();
    s.sort_by(f64::total_cmp);
    let q = |f: f64| s[((f * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)];
    let iqr = q(0.75) - q(0.25);
    let spread = if iqr > 0.0 { sd.min(iqr / 1.34) } else { sd };
    let h = (0.9 * spread * n.powf(-0.2)).max(1e-3);
    let (lo, hi) = (s[0] - 3.0 * h, s[s.len() - 1] + 3.0 * h);
    let g = 512;
    let d = (hi - lo) / (g - 1) as f64;
    // the sample binned linearly onto the grid, then convolved with the kernel (cut at 4h)
    let mut w = vec![0.0; g];
    for &y in &s {
        let f = (y - lo) / d;
        let k = (f as usize).min(g - 2);
        let t = f - k as f64;
        w[k] += 1.0 - t;
        w[k + 1] += t;
    }
    let reach = ((4.0 * h / d).ceil() as usize).min(g - 1);
    let kern: Vec<f64> = (0..=reach)
        .map(|j| (-0.5 * (j as f64 * d / h).powi(2)).exp())
        .collect();
    let dens: Vec<f64> = (0..g)
        .map(|k| {
            let (a, b) = (k.saturating_sub(reach), (k + reach).min(g - 1));
            (a..=b).map(|j| w[j] * kern[k.abs_diff(j)]).sum::<f64>()
        })
        .collect();
    let k = (0..g).fold(0, |b, k| if dens[k] > dens[b] { k } else { b });
    let x = lo + d * k as f64;
    if k == 0 || k == g - 1 {
        return x;
    }
    let (a, b, c) = (dens[k - 1], dens[k], dens[k + 1]);
    let den = a - 2.0 * b + c;
    if den < 0.0 {
        x + 0.5 * d * (a - c) / den
    } else {
        x
    }
}

/// Γ of dN/dlog M above `m_min` by maximum likelihood for a power law dN/dM ∝ M^−α (α̂ = 1 +
/// (n − 1)/Σ ln(M/m_min), the unbiased form; error (α̂ − 1)/√n), Γ = 1 − α; None below 5 objects.
pub fn tail_slope(masses: &[f64], m_min: f64) -> Option<(f64, f64, usize)> {
    let tail: Vec<f64> = masses.iter().copied().filter(|&m| m >= m_min).collect();
    let n = tail.len();
    if n < 5 {
        return None;
    }
    let s: f64 = tail.iter().map(|m| (m / m_min).ln()).sum();
    if s <= 0.0 {
        return None;
    }
    let alpha = 1.0 + (n as f64 - 1.0) / s;
    Some((1.0 - alpha, (alpha - 1.0) / (n as f64).sqrt(), n))
}

/// Median, peak (with a bootstrap error from 200 resamples, a fixed seed so that the figure is
/// reproducible) and the slope above `tail_from` (default: 3× the peak, else the median).
pub fn fit(masses: &[f64], tail_from: Option<f64>) -> Fit {
    let n = masses.len();
    let logm: Vec<f64> = masses.iter().map(|m| m.log10()).collect();
    let peak = (n >= 3).then(|| {
        let mode = kde_mode(&logm);
        let mut rng = XorShift(0x2545_F491_4F6C_DD1D);
        let mut modes = Vec::with_capacity(200);
        let mut re = vec![0.0; n];
        for _ in 0..200 {
            for r in re.iter_mut() {
                *r = logm[((rng.next_f64() * n as f64) as usize).min(n - 1)];
            }
            modes.push(kde_mode(&re));
        }
        let mean = modes.iter().sum::<f64>() / modes.len() as f64;
        let sd = (modes.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (modes.len() - 1) as f64)
            .sqrt();
        (10f64.powf(mode), sd)
    });
    let med = median(masses);
    let tail_from = tail_from.unwrap_or_else(|| peak.map_or(med, |p| 3.0 * p.0));
    Fit {
        n,
        median: med,
        peak,
        slope: tail_slope(masses, tail_from),
        tail_from,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Draws from each IMF give back its peak and high-mass slope within the quoted errors
    /// (3σ, the errors being those the plot prints).
    #[test]
    fn drawn_samples_recover_the_peak_and_slope() {
        let mut rng = XorShift(12345);
        // (imf, peak [M☉] of dN/dlog M or None, tail start, its Γ)
        let cases = [
            (Imf::Salpeter, None, 0.1, -1.35),
            (Imf::Kroupa, None, 0.5, -1.3),
            (Imf::ChabrierSingle, Some(0.079), 1.0, -1.3),
            (Imf::ChabrierSystem, Some(0.22), 1.0, -1.3),
        ];
        for (imf, peak, from, gamma) in cases {
            let m = imf.sample(4000, 0.01, 100.0, &mut rng);
            assert!(m.iter().all(|&x| (0.01..=100.0).contains(&x)));
            let f = fit(&m, Some(from));
            let (g, ge, nt) = f.slope.unwrap();
            eprintln!(
                "{}: slope {g:.3} ± {ge:.3} ({nt}), peak {:?}",
                imf.name(),
                f.peak
            );
            assert!(
                (g - gamma).abs() <= 3.0 * ge,
                "{}: slope {g:.3} ± {ge:.3} ({nt} objects) against {gamma}",
                imf.name()
            );
            assert!(ge < 0.15, "{}: slope error {ge}", imf.name());
            if let Some(p) = peak {
                let (got, err) = f.peak.unwrap();
                let dex = (got / p).log10();
                assert!(
                    dex.abs() <= 3.0 * err.max(0.02),
                    "{}: peak {got:.4} ± {err:.3} dex against {p}",
                    imf.name()
                );
            }
        }
    }

    /// The histogram holds every object, and its points integrate back to their number.
    #[test]
    fn histogram_counts_every_object() {
        let mut rng = XorShift(99);
        let m = Imf::Kroupa.sample(537, 0.02, 20.0, &mut rng);
        let h = Histogram::of(&m);
        assert_eq!(h.counts.iter().sum::<usize>(), 537);
        let total: f64 = h.points().iter().map(|p| p.1 * h.width()).sum();
        assert!((total - 537.0).abs() < 1e-9);
        assert!(h.edges[0] < m.iter().cloned().fold(f64::INFINITY, f64::min).log10());
        let one = Histogram::of(&[0.3]);
        assert_eq!(one.counts, vec![1]);
    }

    /// The IMFs are continuous at their joins and have their slopes.
    #[test]
    fn imfs_are_continuous_with_their_slopes() {
        for imf in ALL {
            for join in [0.08, 0.5, 1.0] {
                let (a, b) = (
                    imf.dn_dlogm(join * 0.999_999),
                    imf.dn_dlogm(join * 1.000_001),
                );
                assert!((a / b - 1.0).abs() < 1e-4, "{} at {join}", imf.name());
            }
            let g = (imf.dn_dlogm(20.0) / imf.dn_dlogm(10.0)).log2();
            let want = if imf == Imf::Salpeter { -1.35 } else { -1.3 };
            assert!((g - want).abs() < 1e-9, "{}: {g}", imf.name());
        }
        let g = (Imf::Kroupa.dn_dlogm(0.04) / Imf::Kroupa.dn_dlogm(0.02)).log2();
        assert!((g - 0.7).abs() < 1e-9);
    }
}
