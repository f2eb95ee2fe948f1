//! Will a dump fit in memory? Reading one holds the file's bytes and the arrays decoded from
//! them while the state is built, and a run then adds its tree and derived arrays: about 2 ×
//! the file plus ≈ 450 bytes a particle at the peak (README "Speed": 405–430 bytes a particle
//! measured at 2×10⁵). A dump that would not fit is refused before anything is allocated for
//! it, with the numbers, instead of being ended by the kernel's out-of-memory kill.

use std::path::Path;

/// Bytes a particle costs a run at its peak, beside the dump's own bytes (an upper estimate).
pub const BYTES_PER_PARTICLE: u64 = 450;
/// The same for each rank of a several-rank run, plus the exchange buffers: a replicated run's
/// rank holds the whole run (560 bytes a particle measured at 1.03×10⁶ on 2 ranks, README
/// "Several ranks"); a distributed run's its share, for which with its halo 560–630 bytes an
/// own particle were measured at 3.7×10⁵ on 2 and 4 ranks.
pub const BYTES_PER_PARTICLE_RANKS: u64 = 600;

/// The memory available to this process in bytes: `SPH_MEMORY_AVAILABLE` (bytes) when set,
/// else the kernel's MemAvailable; `None` where neither can be read (then nothing is refused).
pub fn available() -> Option<u64> {
    if let Ok(v) = std::env::var("SPH_MEMORY_AVAILABLE") {
        return v.trim().parse().ok();
    }
    kernel_bytes("/proc/meminfo", "MemAvailable:")
}

/// This process's peak resident memory in bytes so far (the kernel's VmHWM), where it can
/// be read.
pub fn peak_memory() -> Option<u64> {
    kernel_bytes("/proc/self/status", "VmHWM:")
}

/// The value of a `key: N kB` line of a kernel status file, in bytes.
fn kernel_bytes(file: &str, key: &str) -> Option<u64> {
    let s = std::fs::read_to_string(file).ok()?;
    let kb: u64 = s
        .lines()
        .find_map(|l| l.strip_prefix(key))?
        .split_whitespace()
        .next()?
        .parse()
        .ok()?;
    Some(kb * 1024)
}

/// Bytes a particle costs one process: on one rank, or on each of several.
fn per_particle(ranks: usize) -> u64 {
    if ranks > 1 {
        BYTES_PER_PARTICLE_RANKS
    } else {
        BYTES_PER_PARTICLE
    }
}

/// What reading `n` particles from a file of `file_len` bytes and running them needs, in one
/// process of a run on `ranks` ranks.
pub fn needed(n: u64, file_len: u64, ranks: usize) -> u64 {
    file_len
        .saturating_mul(2)
        .saturating_add(n.saturating_mul(per_particle(ranks)))
}

/// Err with a one-line reason when `n` particles from a file of `file_len` bytes would not fit
/// in `avail` bytes, shared by `on_node` processes of a run on `ranks` ranks (every rank holds
/// the whole run, so each of those on one node needs it all).
pub fn check(
    n: u64,
    file_len: u64,
    avail: u64,
    ranks: usize,
    on_node: usize,
) -> Result<(), String> {
    check_of(None, n, file_len, avail, ranks, on_node)
}

/// [`check`] where each rank reads and runs only its share of the dump's `total`
/// particles: `n` of them, from `file_len` bytes of the file (a distributed run).
pub fn check_share(
    total: u64,
    n: u64,
    file_len: u64,
    avail: u64,
    ranks: usize,
    on_node: usize,
) -> Result<(), String> {
    check_of(Some(total), n, file_len, avail, ranks, on_node)
}

/// [`check`] of `n` particles, a share of `total` where given.
fn check_of(
    total: Option<u64>,
    n: u64,
    file_len: u64,
    avail: u64,
    ranks: usize,
    on_node: usize,
) -> Result<(), String> {
    let one = needed(n, file_len, ranks);
    let need = one.saturating_mul(on_node.max(1) as u64);
    if need <= avail {
        return Ok(());
    }
    let who = if on_node > 1 {
        format!(
            " on each of the {on_node} ranks on this node ({} in all)",
            size(need)
        )
    } else {
        String::new()
    };
    let (what, of_them) = match total {
        Some(t) => (
            format!("holds {t} particles, {n} of them this rank's share"),
            " of them",
        ),
        None => (format!("holds {n} particles"), ""),
    };
    let instead = if on_node > 1 {
        ", or fewer ranks a node"
    } else if total.is_some() {
        ", or more ranks"
    } else {
        ""
    };
    Err(format!(
        "{what}: reading and running them needs about {}{who} (2 x the file's {}{of_them} + {} bytes a particle), and {} is available (MemAvailable, or SPH_MEMORY_AVAILABLE); use a machine with more memory{instead}",
        size(one),
        size(file_len),
        per_particle(ranks),
        size(avail),
    ))
}

/// Bytes in the largest binary unit that keeps a leading digit.
pub fn size(b: u64) -> String {
    let units = [("GiB", 1u64 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)];
    units
        .iter()
        .find(|&&(_, u)| b >= u)
        .map_or(format!("{b} bytes"), |&(name, u)| {
            format!("{:.2} {name}", b as f64 / u as f64)
        })
}

/// The particle count a dump's header declares, from its first bytes (None if they do not
/// parse as a header: the full read then reports what is wrong).
pub fn declared_particles(path: &Path) -> Option<(u64, u64)> {
    let len = std::fs::metadata(path).ok()?.len();
    let n = header(path)?.int("nparttot")?;
    Some((u64::try_from(n).ok()?, len))
}

/// A dump's file id and header, from its first bytes (None if they do not parse).
pub fn header(path: &Path) -> Option<super::dump::Dump> {
    use std::io::Read;
    let f = std::fs::File::open(path).ok()?;
    let mut prefix = Vec::new();
    f.take(1 << 20).read_to_end(&mut prefix).ok()?;
    super::dump::Dump::header_from_bytes(&prefix).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dump_too_large_for_the_memory_is_refused_with_the_numbers() {
        // 10⁸ particles from a 9 GB file against 16 GiB: 18 GB + 45 GB needed
        let e = check(100_000_000, 9_000_000_000, 16 << 30, 1, 1).unwrap_err();
        assert!(
            e.contains("holds 100000000 particles") && e.contains("16.00 GiB is available"),
            "{e}"
        );
        assert!(check(1_000_000, 90_000_000, 16 << 30, 1, 1).is_ok());
        assert_eq!(needed(10, 1000, 1), 2000 + 10 * BYTES_PER_PARTICLE);
        // 10⁷ particles fit one rank in 8 GiB (0.9 + 4.5 GB), not four ranks on that node
        assert!(check(10_000_000, 450_000_000, 8 << 30, 1, 1).is_ok());
        let e = check(10_000_000, 450_000_000, 8 << 30, 4, 4).unwrap_err();
        assert!(e.contains("on each of the 4 ranks on this node"), "{e}");
        assert!(e.contains("fewer ranks a node"), "{e}");
        // a distributed rank needs its share: 10⁸ particles fit 8 ranks of 16 GiB each
        assert!(check_share(100_000_000, 12_500_000, 1_125_000_000, 16 << 30, 8, 1).is_ok());
        let e = check_share(100_000_000, 50_000_000, 4_500_000_000, 16 << 30, 2, 1).unwrap_err();
        assert!(
            e.contains("holds 100000000 particles, 50000000 of them this rank's share")
                && e.contains("or more ranks"),
            "{e}"
        );
    }
}
