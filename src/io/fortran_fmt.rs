//! Fortran-style number formatting for the text files Phantom writes (`.ev`, `.sink`, `.in`).

/// Fortran `ESw.d` (= `1PEw.d`): one digit before the point, `d` decimals, exponent `E±dd`
/// (three digits when needed, with the `E` kept, which sarracen and Splash both read),
/// right-justified in `w` characters.
pub fn es(x: f64, w: usize, d: usize) -> String {
    let s = if x.is_finite() {
        let m = format!("{:.*e}", d, x);
        let (mant, exp) = m.split_once('e').unwrap_or((&m, "0"));
        let e: i32 = exp.parse().unwrap_or(0);
        let sign = if e < 0 { '-' } else { '+' };
        format!("{mant}E{sign}{:02}", e.abs())
    } else if x.is_nan() {
        "NaN".to_string()
    } else if x > 0.0 {
        "Infinity".to_string()
    } else {
        "-Infinity".to_string()
    };
    format!("{s:>w$}")
}

/// A real as Phantom's `.in` writer prints it: `es10.3` for |x| ≥ 1e4 or 0 < |x| < 1e-3 (or when
/// `force_es`); a whole number ≥ 10 as `10.`; otherwise fixed notation with up to 9 significant
/// digits, trailing zeros removed but at least three decimals (`0.300`, `1.66666667`).
pub fn in_real(x: f64, force_es: bool) -> String {
    let ax = x.abs();
    if force_es || ax >= 1e4 || (ax > 0.0 && ax < 1e-3) {
        return es(x, 10, 3).trim_start().to_string();
    }
    if ax >= 10.0 && x.fract() == 0.0 {
        return format!("{}.", x as i64);
    }
    let intdigits = if ax >= 1.0 {
        ax.log10().floor() as i32 + 1
    } else {
        0
    };
    let decimals = (9 - intdigits).max(3) as usize;
    let mut s = format!("{:.*}", decimals, x);
    while s.ends_with('0') && s.len() - s.find('.').unwrap_or(0) > 4 {
        s.pop();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn es_matches_fortran() {
        assert_eq!(es(0.0, 18, 10), "  0.0000000000E+00");
        assert_eq!(es(797.72074655, 18, 10), "  7.9772074655E+02");
        assert_eq!(es(-1.9444444444e-3, 18, 10), " -1.9444444444E-03");
        assert_eq!(es(1.6e5, 10, 3), " 1.600E+05");
        assert_eq!(es(1.234e-120, 18, 10), " 1.2340000000E-120");
    }
    #[test]
    fn in_reals_match_phantom() {
        for (x, s) in [
            (0.3, "0.300"),
            (0.006, "0.006"),
            (1.666666666666667, "1.66666667"),
            (10.0, "10."),
            (5.0, "5.000"),
            (8226.99778, "8226.99778"),
            (0.809816547, "0.809816547"),
            (1.6e5, "1.600E+05"),
            (1e-10, "1.000E-10"),
            (0.0, "0.000"),
            (-1.0, "-1.000"),
            (2.381, "2.381"),
            (0.05, "0.050"),
        ] {
            assert_eq!(in_real(x, false), s, "{x}");
        }
        assert_eq!(in_real(1e-4, true), "1.000E-04");
        assert_eq!(in_real(1e-2, true), "1.000E-02");
    }
}
