//! `sph info <dump>`: the header (time, counts, units, EOS) and each array's min and max, for our
//! dumps and Phantom's alike.

use crate::error::Result;
use crate::io::dump::{DTYPES, Value};
use crate::io::snapshot::read_dump;
use std::fmt::Write;
use std::path::Path;

pub fn info(path: &Path) -> Result<String> {
    let d = read_dump(path)?;
    let mut s = String::new();
    let g = |t: &str| d.real(t).map_or("-".to_string(), |v| format!("{v:.10e}"));
    let _ = writeln!(s, "file        {}", path.display());
    let _ = writeln!(s, "file id     {}", d.fileid);
    let _ = writeln!(
        s,
        "kind        {}",
        if d.is_full() {
            "full dump"
        } else {
            "small dump"
        }
    );
    let _ = writeln!(s, "time        {}", g("time"));
    let npt = d.array("npartoftype");
    let _ = writeln!(
        s,
        "particles   {} (by type: {})  sinks {}",
        d.int("nparttot").unwrap_or(0),
        npt.iter()
            .map(|x| format!("{}", *x as i64))
            .collect::<Vec<_>>()
            .join(" "),
        d.int("nptmass").unwrap_or(0)
    );
    let ieos = d.int("ieos").unwrap_or(0);
    let eos = match ieos {
        1 => "isothermal",
        2 => "adiabatic",
        8 => "barotropic",
        _ => "other",
    };
    let _ = writeln!(
        s,
        "eos         ieos = {ieos} ({eos}), gamma = {}, polyk = {}",
        g("gamma"),
        d.real("RK2")
            .map_or("-".into(), |v| format!("{:.10e}", v / 1.5))
    );
    let _ = writeln!(
        s,
        "units [cgs] udist = {}, umass = {}, utime = {}",
        g("udist"),
        g("umass"),
        g("utime")
    );
    let _ = writeln!(
        s,
        "hfact       {}   massoftype(1) = {:.10e}",
        g("hfact"),
        d.array("massoftype").first().copied().unwrap_or(0.0)
    );
    if d.ranks > 1 {
        let _ = writeln!(
            s,
            "MPI dump    written by {} ranks (nblocks); read as one set of blocks: the particles in rank order, the sinks once",
            d.ranks
        );
    }
    let _ = writeln!(s, "\nheader:");
    for ty in DTYPES {
        for (t, v) in &d.header[ty as usize] {
            match v {
                Value::I(i) => {
                    let _ = writeln!(s, "  {:<8} {t:<16} {i}", ty.name());
                }
                Value::R(r) => {
                    let _ = writeln!(s, "  {:<8} {t:<16} {r:.10e}", ty.name());
                }
            }
        }
    }
    for (k, b) in d.blocks.iter().enumerate() {
        let _ = writeln!(
            s,
            "\nblock {} ({}): {} entries",
            k + 1,
            if k == 0 { "particles" } else { "sinks" },
            b.n
        );
        for (t, a) in &b.arrays {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for i in 0..a.len() {
                let v = a.get(i);
                lo = lo.min(v);
                hi = hi.max(v);
            }
            let _ = writeln!(
                s,
                "  {:<16} {:<7} min {lo:>14.6e}  max {hi:>14.6e}",
                t,
                a.dtype().name()
            );
        }
    }
    Ok(s)
}
