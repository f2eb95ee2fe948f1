//! The line format of Phantom's `.in` files (phantom-formats.md §6.1): `key = value ! comment`,
//! `#` comments, blank lines. Reading gives (line number, key, value); writing reproduces
//! Phantom's column layout exactly.

use super::fortran_fmt::in_real;

/// One `key = value` line as read: 1-based line number, key, raw value text.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    pub line: usize,
    pub key: String,
    pub value: String,
}

/// Split a `.in` text into entries. A non-comment line without `=` is an error (line, message).
pub fn parse(text: &str) -> Result<Vec<Entry>, (usize, String)> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some((k, rest)) = line.split_once('=') else {
            return Err((i + 1, format!("expected 'key = value', found '{line}'")));
        };
        let value = rest.split('!').next().unwrap_or("").trim();
        let key = k.trim();
        if key.is_empty() {
            return Err((i + 1, "missing key before '='".into()));
        }
        out.push(Entry {
            line: i + 1,
            key: key.to_string(),
            value: value.to_string(),
        });
    }
    Ok(out)
}

/// Parse a Fortran list-directed real (`1e-3`, `1.d-3`, `10.`).
pub fn real(v: &str) -> Option<f64> {
    let s = v.trim().replace(['d', 'D'], "e");
    let x: f64 = s.parse().ok()?;
    x.is_finite().then_some(x)
}

pub fn int(v: &str) -> Option<i64> {
    v.trim().parse().ok()
}

pub fn logical(v: &str) -> Option<bool> {
    match v.trim().to_ascii_lowercase().as_str() {
        "t" | ".true." | "true" | ".t." => Some(true),
        "f" | ".false." | "false" | ".f." => Some(false),
        _ => None,
    }
}

/// `hhh:mm[:ss]` → seconds (Phantom's time-value rule); a plain number is seconds.
pub fn time_value(v: &str) -> Option<f64> {
    if v.contains(':') {
        let parts: Vec<&str> = v.trim().split(':').collect();
        if parts.len() > 3 {
            return None;
        }
        let mut secs = 0.0;
        let mut scale = 3600.0;
        for p in parts {
            let x: f64 = p.trim().parse().ok()?;
            if x < 0.0 {
                return None;
            }
            secs += x * scale;
            scale /= 60.0;
        }
        Some(secs)
    } else {
        real(v)
    }
}

/// The value column of an option line: right-justified in 10, longer ones in full.
fn field(v: &str, long_pad: usize) -> String {
    if v.len() <= 10 {
        format!("{v:>10}    ")
    } else {
        format!("{v}{}", " ".repeat(long_pad))
    }
}

fn line(key: &str, value_field: String, comment: &str) -> String {
    format!("{key:>20} =  {value_field}! {comment}\n")
}

pub fn real_line(key: &str, x: f64, comment: &str) -> String {
    let force = matches!(key, "tolh" | "tolv" | "rhocrit3" | "rhocrit4");
    line(key, field(&in_real(x, force), 2), comment)
}

pub fn int_line(key: &str, x: i64, comment: &str) -> String {
    line(key, field(&x.to_string(), 2), comment)
}

pub fn logical_line(key: &str, x: bool, comment: &str) -> String {
    line(key, field(if x { "T" } else { "F" }, 2), comment)
}

pub fn string_line(key: &str, s: &str, comment: &str) -> String {
    line(key, field(s, 3), comment)
}

/// `hhh:mm` time field.
pub fn time_line(key: &str, secs: f64, comment: &str) -> String {
    let mins = (secs / 60.0).round() as i64;
    line(
        key,
        field(&format!("{:03}:{:02}", mins / 60, mins % 60), 2),
        comment,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn lines_match_phantom_layout() {
        assert_eq!(
            real_line("tmax", 1.6e5, "end time"),
            "                tmax =   1.600E+05    ! end time\n"
        );
        assert_eq!(
            real_line("dtmax", 8226.99778, "time between dumps"),
            "               dtmax =  8226.99778    ! time between dumps\n"
        );
        assert_eq!(
            real_line("tmax", 0.809816547, "end time"),
            "                tmax =  0.809816547  ! end time\n"
        );
        assert_eq!(
            int_line("nfulldump", 10, "full dump every n dumps"),
            "           nfulldump =          10    ! full dump every n dumps\n"
        );
        assert_eq!(
            time_line("dtwallmax", 24.0 * 3600.0, "x"),
            "           dtwallmax =      024:00    ! x\n"
        );
        assert_eq!(
            string_line(
                "logfile",
                "cluster01.log",
                "file to which output is directed"
            ),
            "             logfile =  cluster01.log   ! file to which output is directed\n"
        );
        assert_eq!(
            logical_line("curlv", false, "output curl v in dump files"),
            "               curlv =           F    ! output curl v in dump files\n"
        );
    }
    #[test]
    fn values_parse() {
        assert_eq!(real("1.d-3"), Some(1e-3));
        assert_eq!(real("10."), Some(10.0));
        assert_eq!(time_value("024:00"), Some(86400.0));
        assert_eq!(logical(".true."), Some(true));
        assert!(real("abc").is_none());
    }
}
