//! Sink accretion rates from M(t): the slope of a least-squares line through the samples in
//! consecutive windows (robust to the step-like growth of a sink that takes one particle at a
//! time), and Shu's rate 0.975 c_s³/G for comparison (Shu 1977).

/// Windows [t0, t0 + w), [t0 + w, t0 + 2w), … from `start` while they end by the last sample;
/// in each with at least 3 samples, (t0, t1, dM/dt).
pub fn windowed_rates(t: &[f64], m: &[f64], start: f64, w: f64) -> Vec<(f64, f64, f64)> {
    let mut out = Vec::new();
    let tend = t.last().copied().unwrap_or(start);
    let mut t0 = start;
    while t0 + w <= tend * (1.0 + 1e-12) {
        let t1 = t0 + w;
        let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (&ti, &mi) in t.iter().zip(m) {
            if ti >= t0 && ti < t1 {
                let x = ti - t0;
                n += 1.0;
                sx += x;
                sy += mi;
                sxx += x * x;
                sxy += x * mi;
            }
        }
        let den = n * sxx - sx * sx;
        if n >= 3.0 && den > 0.0 {
            out.push((t0, t1, (n * sxy - sx * sy) / den));
        }
        t0 = t1;
    }
    out
}

/// Samples of one sink from rows of a sink file (time, mass), keeping the last of repeated times.
pub fn mass_history(rows: &[(usize, Vec<f64>)], sink: usize) -> (Vec<f64>, Vec<f64>) {
    let mut t: Vec<f64> = Vec::new();
    let mut m: Vec<f64> = Vec::new();
    for (id, r) in rows {
        if *id != sink {
            continue;
        }
        if t.last() == Some(&r[0]) {
            *m.last_mut().unwrap() = r[4];
        } else {
            t.push(r[0]);
            m.push(r[4]);
        }
    }
    (t, m)
}

/// Shu's accretion rate 0.975 c_s³/G (any consistent units).
pub fn shu_rate(cs: f64, g: f64) -> f64 {
    0.975 * cs.powi(3) / g
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A known M(t) = 2 + 3t + steps of 0.01: the windowed slope is 3.
    #[test]
    fn windowed_rate_of_a_known_history() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 * 0.01).collect();
        let m: Vec<f64> = t
            .iter()
            .map(|&x| 2.0 + 3.0 * x + 0.01 * ((x * 300.0).floor() - x * 300.0))
            .collect();
        let r = windowed_rates(&t, &m, 0.0, 1.0);
        assert_eq!(r.len(), 9);
        for (_, _, s) in r {
            assert!((s - 3.0).abs() < 0.01, "{s}");
        }
    }
}
