//! A dump of particles held across the ranks, written as the one-rank run writes it: each
//! rank makes the dump of its own particles with the whole run's header, the arrays' layout
//! is agreed, and rank 0 writes the file while each array comes to it a
//! window at a time (`Dump::write_parts`). So no rank holds more than its own particles and
//! a window of the others' — the peak memory of a rank falls with R — and the file is byte
//! for byte the one-rank run's.

use super::comm::Collective;
use crate::io::dump::{DType, Dump};

/// Particles a window of the gathered write brings to rank 0 at once (2 MiB of doubles).
pub const WINDOW: usize = 1 << 18;

/// Write `part` — this rank's particles, number `first` on in the global order, in its first
/// block; its header counting every rank's (`snapshot::to_dump_of`) — as one file to `sink`
/// on rank 0 (the others' sinks receive the header alone; pass `std::io::sink()`).
/// Collective. Err (the same on every rank) where ranks holding particles would write
/// different arrays, or the header's count is not the ranks'.
pub fn write_across<C: Collective + ?Sized>(
    c: &C,
    part: &mut Dump,
    first: usize,
    window: usize,
    sink: &mut dyn std::io::Write,
) -> Result<std::io::Result<()>, String> {
    let mine = part.blocks.first().map_or(0, |b| b.n);
    let mut total = [mine as u64];
    c.sum_u64(&mut total);
    let total = total[0] as usize;
    if part.int("nparttot") != Some(total as i64) {
        return Err(format!(
            "the ranks hold {total} particles but the dump's header counts {:?}",
            part.int("nparttot")
        ));
    }
    // the particle arrays' layout: the first rank with particles', which all others that
    // hold any must share
    let desc = |b: Option<&crate::io::dump::Block>| -> Vec<u8> {
        let mut v = Vec::new();
        for (tag, d) in b.map(|b| b.arrays.as_slice()).unwrap_or_default() {
            v.extend(crate::io::fortran::pad(tag, 16));
            v.push(d.dtype() as u8);
        }
        v
    };
    let mut me = (mine as u64).to_le_bytes().to_vec();
    me.extend(desc(part.blocks.first()));
    let all = c.all_to_all(&vec![me; c.size()]);
    let holds = |m: &Vec<u8>| m.get(..8).is_some_and(|b| b.iter().any(|&x| x != 0));
    let pick = all.iter().find(|m| holds(m)).unwrap_or(&all[0]);
    if let Some(q) = all.iter().position(|m| holds(m) && m[8..] != pick[8..]) {
        return Err(format!(
            "rank {q} would write other particle arrays than the first rank holding particles"
        ));
    }
    let layout: Vec<(String, DType)> = pick[8..]
        .chunks_exact(17)
        .map(|e| {
            let tag = String::from_utf8_lossy(&e[..16]).trim_end().to_string();
            (tag, crate::io::dump::DTYPES[e[16] as usize & 7])
        })
        .collect();
    let size = c.size();
    let mut gather = |bytes: Vec<u8>| {
        let mut send = vec![Vec::new(); size];
        send[0] = bytes;
        c.all_to_all(&send).concat()
    };
    Ok(part.write_parts(sink, first, total, &layout, window, &mut gather))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domains::comm::on_threads;
    use crate::io::dump::{Block, Data};

    /// A dump of `n` particles with arrays of several types, `r` of them held (the header
    /// counting all `n`, of the first type), and one sink.
    fn dump(n: usize, r: std::ops::Range<usize>) -> Dump {
        let k = n as i64;
        let mut d = Dump::new("FT:Phantom:test", false);
        d.push_int(DType::Int, "nparttot", k);
        for t in 0..8 {
            d.push_int(DType::Int, "npartoftype", if t == 0 { k } else { 0 });
        }
        d.push_int(DType::I8, "nparttot", k);
        for t in 0..8 {
            d.push_int(DType::I8, "npartoftype", if t == 0 { k } else { 0 });
        }
        d.push_real(DType::Real, "time", 0.5);
        let f = |k: usize| {
            r.clone()
                .map(|i| (i * 7 + k) as f64 * 0.37)
                .collect::<Vec<_>>()
        };
        d.blocks.push(Block {
            n: r.len(),
            arrays: vec![
                (
                    "itype".into(),
                    Data::I1(r.clone().map(|i| (i % 3) as i8).collect()),
                ),
                (
                    "iorig".into(),
                    Data::I8(r.clone().map(|i| (n - i) as i64).collect()),
                ),
                ("x".into(), Data::Real(f(1))),
                ("vx".into(), Data::Real(f(2))),
                (
                    "h".into(),
                    Data::R4(f(3).iter().map(|&x| x as f32).collect()),
                ),
            ],
        });
        d.blocks.push(Block {
            n: 1,
            arrays: vec![("m".into(), Data::Real(vec![0.25]))],
        });
        d
    }

    #[test]
    fn a_dump_written_across_ranks_is_the_one_rank_file() {
        for (n, ranks, window) in [(100, 3, 7), (100, 4, 1000), (5, 4, 2), (37, 2, 37)] {
            let bytes = dump(n, 0..n).to_bytes();
            let out = on_threads(ranks, |c| {
                // uneven shares, some empty
                let cut = |q: usize| n * q * q / (ranks * ranks);
                let r = cut(c.rank())..cut(c.rank() + 1);
                let mut p = dump(n, r.clone());
                if r.is_empty() {
                    // (a rank holding none may name other arrays: its layout is not used)
                    p.blocks[0].arrays.pop();
                }
                let mut buf = Vec::new();
                let res = write_across(c, &mut p, r.start, window, &mut buf);
                (res.map(|r| r.is_ok()), buf)
            });
            assert!(out.iter().all(|(r, _)| *r == Ok(true)), "{n} {ranks}");
            assert!(
                out[0].1 == bytes,
                "{n} particles, {ranks} ranks, window {window}"
            );
        }
        // ranks holding particles that would write other arrays: refused on every rank
        let out = on_threads(2, |c| {
            let r = 10 * c.rank()..10 * (c.rank() + 1);
            let mut p = dump(20, r.clone());
            if c.rank() == 1 {
                p.blocks[0].arrays.pop();
            }
            write_across(c, &mut p, r.start, 4, &mut std::io::sink()).map(|r| r.is_ok())
        });
        assert!(
            out.iter()
                .all(|r| r.as_ref().is_err_and(|e| e.contains("rank 1")))
        );
    }
}
