//! File naming, as Phantom names its files: dumps `<prefix>_NNNNN` (phantom-formats.md
//! §1.11), the setup's `<prefix>_NNNNN.tmp`, and the log (and with it the `.ev` and sink files)
//! `<prefix>NN.log`, whose number goes up by one per run.

/// Dump naming: `<prefix>_NNNNN` (phantom-formats.md §1.11).
pub fn dump_name(prefix: &str, n: i64) -> String {
    format!("{prefix}_{n:05}")
}

/// Split a dump name into prefix, number and whether it is the setup's `.tmp` file.
pub fn parse_dump_name(name: &str) -> Option<(String, i64, bool)> {
    let (stem, tmp) = match name.strip_suffix(".tmp") {
        Some(s) => (s, true),
        None => (name, false),
    };
    let (prefix, num) = stem.rsplit_once('_')?;
    let n: i64 = num.parse().ok()?;
    Some((prefix.to_string(), n, tmp))
}

/// The dump prefix of a dump file name (`iso_00003` → `iso`).
pub fn prefix_of(dumpfile: &str) -> String {
    parse_dump_name(dumpfile)
        .map(|x| x.0)
        .unwrap_or_else(|| dumpfile.to_string())
}

/// `iso01.log` → (`iso01`, `01`): the log file's stem and its trailing run number.
pub fn log_number(logfile: &str) -> (&str, &str) {
    let stem = logfile.strip_suffix(".log").unwrap_or(logfile);
    let base = stem.trim_end_matches(|c: char| c.is_ascii_digit());
    (stem, &stem[base.len()..])
}

/// `iso01.log` → `iso02.log`.
pub fn bump_logfile(s: &str) -> String {
    let (stem, digits) = log_number(s);
    if digits.is_empty() {
        return format!("{stem}02.log");
    }
    let base = &stem[..stem.len() - digits.len()];
    let n: u64 = digits.parse().unwrap_or(1);
    format!("{base}{:0width$}.log", n + 1, width = digits.len())
}
