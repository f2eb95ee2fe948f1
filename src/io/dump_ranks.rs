//! Phantom's MPI dumps: one set of array blocks per rank (phantom-formats.md §1.6). The header's
//! `nblocks` is the number of ranks that wrote the file; the body's first record counts
//! `narraylengths × nblocks` array blocks, and each rank in turn writes its `narraylengths`
//! block-header records followed by its arrays. Block 1 of each rank holds that rank's
//! particles; block 2 its copy of the sinks, which every rank holds whole, so the copies repeat.
//! A dump here is always held as one set of blocks: a file from R ranks is merged on reading
//! (particles in rank order, the sinks once), and can be split again for writing.

use super::dump::{Block, Data};

impl Data {
    /// Entries `r` of this array.
    pub fn slice(&self, r: std::ops::Range<usize>) -> Data {
        match self {
            Data::Int(v) => Data::Int(v[r].to_vec()),
            Data::I1(v) => Data::I1(v[r].to_vec()),
            Data::I2(v) => Data::I2(v[r].to_vec()),
            Data::I4(v) => Data::I4(v[r].to_vec()),
            Data::I8(v) => Data::I8(v[r].to_vec()),
            Data::Real(v) => Data::Real(v[r].to_vec()),
            Data::R4(v) => Data::R4(v[r].to_vec()),
            Data::R8(v) => Data::R8(v[r].to_vec()),
        }
    }

    /// Append `other` if it is of the same type (false if not).
    fn append(&mut self, other: &Data) -> bool {
        match (self, other) {
            (Data::Int(a), Data::Int(b)) | (Data::I4(a), Data::I4(b)) => a.extend_from_slice(b),
            (Data::I1(a), Data::I1(b)) => a.extend_from_slice(b),
            (Data::I2(a), Data::I2(b)) => a.extend_from_slice(b),
            (Data::I8(a), Data::I8(b)) => a.extend_from_slice(b),
            (Data::Real(a), Data::Real(b)) | (Data::R8(a), Data::R8(b)) => a.extend_from_slice(b),
            (Data::R4(a), Data::R4(b)) => a.extend_from_slice(b),
            _ => return false,
        }
        true
    }
}

/// The sinks' block (block 2 of each rank).
const SINKS: usize = 1;

/// One set of blocks from the per-rank sets of a file (`ranks[r][k]` = rank r's block k):
/// particle blocks concatenated in rank order (a rank with none contributes nothing), the
/// sinks from the first rank that has them. Errors name the rank and block (1-based).
pub fn merge(ranks: Vec<Vec<Block>>) -> Result<Vec<Block>, String> {
    let nal = ranks.first().map_or(0, |b| b.len());
    let mut out: Vec<Block> = vec![Block::default(); nal];
    for (r, blocks) in ranks.into_iter().enumerate() {
        for (k, b) in blocks.into_iter().enumerate() {
            let o = &mut out[k];
            if b.n == 0 {
                // (a set read for none of its particles still names their arrays)
                if o.arrays.is_empty() {
                    *o = b;
                }
                continue;
            }
            if o.n == 0 {
                *o = b;
                continue;
            }
            if k == SINKS {
                // every rank's copy of the same sinks
                continue;
            }
            let same = o.arrays.len() == b.arrays.len()
                && o.arrays
                    .iter()
                    .zip(&b.arrays)
                    .all(|((t1, d1), (t2, d2))| t1 == t2 && d1.dtype() == d2.dtype());
            if !same {
                let tags = |b: &Block| {
                    b.arrays
                        .iter()
                        .map(|(t, _)| t.as_str())
                        .collect::<Vec<_>>()
                        .join(",")
                };
                return Err(format!(
                    "rank {}'s array block {} holds arrays [{}], unlike the first rank's [{}]",
                    r + 1,
                    k + 1,
                    tags(&b),
                    tags(o)
                ));
            }
            for ((t, d1), (_, d2)) in o.arrays.iter_mut().zip(&b.arrays) {
                if !d1.append(d2) {
                    return Err(format!("rank {}'s array '{t}' is of another type", r + 1));
                }
            }
            o.n += b.n;
        }
    }
    Ok(out)
}

/// The per-rank sets a file from `ranks` ranks holds for these blocks: the particle blocks
/// cut into `ranks` contiguous shares (as nearly equal as they go), the sinks repeated in
/// every rank's set, as Phantom's MPI build writes them.
pub fn split(blocks: &[Block], ranks: usize) -> Vec<Vec<Block>> {
    (0..ranks)
        .map(|r| {
            blocks
                .iter()
                .enumerate()
                .map(|(k, b)| {
                    if k == SINKS {
                        return b.clone();
                    }
                    let range = b.n * r / ranks..b.n * (r + 1) / ranks;
                    Block {
                        n: range.len(),
                        arrays: if range.is_empty() {
                            Vec::new()
                        } else {
                            b.arrays
                                .iter()
                                .map(|(t, d)| (t.clone(), d.slice(range.clone())))
                                .collect()
                        },
                    }
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::dump::{DType, Dump};

    fn sample(n: usize) -> Dump {
        let mut d = Dump::new("FT:test", false);
        d.push_int(DType::Int, "nparttot", n as i64);
        d.push_int(DType::Int, "nblocks", 1);
        d.push_real(DType::Real, "time", 0.5);
        d.blocks.push(Block {
            n,
            arrays: vec![
                ("iorig".into(), Data::I8((1..=n as i64).collect())),
                (
                    "x".into(),
                    Data::Real((0..n).map(|i| i as f64 * 0.1).collect()),
                ),
                (
                    "h".into(),
                    Data::R4((0..n).map(|i| 1.0 + i as f32).collect()),
                ),
            ],
        });
        d.blocks.push(Block {
            n: 2,
            arrays: vec![("m".into(), Data::Real(vec![0.25, 0.5]))],
        });
        d
    }

    #[test]
    fn files_from_several_ranks_read_as_one() {
        let d = sample(10);
        let mut one = Vec::new();
        d.write_ranks_to(&mut one, 1).unwrap();
        assert_eq!(one, d.to_bytes());
        // 12 ranks for 10 particles: two ranks hold none
        for ranks in [2, 3, 12] {
            let mut b = Vec::new();
            d.write_ranks_to(&mut b, ranks).unwrap();
            let back = Dump::from_bytes(&b).unwrap();
            assert_eq!(back.ranks, ranks);
            assert_eq!(back.int("nblocks"), Some(ranks as i64));
            assert_eq!(back.blocks, d.blocks, "{ranks} ranks");
            // and written back as one rank, the one-rank file
            let mut again = Vec::new();
            back.write_ranks_to(&mut again, 1).unwrap();
            assert_eq!(again, one);
        }
    }

    #[test]
    fn a_rank_count_that_does_not_divide_the_blocks_is_refused() {
        let d = sample(4);
        let mut b = Vec::new();
        d.write_ranks_to(&mut b, 2).unwrap();
        // the header's default-int values record, 8 bytes of (nparttot, nblocks) = (4, 2):
        // say 3 ranks instead
        let rec: Vec<u8> = [8i32, 4, 2].iter().flat_map(|v| v.to_le_bytes()).collect();
        let at = b.windows(12).position(|w| w == rec).unwrap();
        b[at + 8..at + 12].copy_from_slice(&3i32.to_le_bytes());
        let e = Dump::from_bytes(&b).unwrap_err();
        assert!(
            e.contains("nblocks = 3") && e.contains("4 array blocks"),
            "{e}"
        );
    }

    #[test]
    fn ranks_with_other_arrays_are_refused() {
        let block = |tag: &str| Block {
            n: 1,
            arrays: vec![(tag.into(), Data::Real(vec![1.0]))],
        };
        let e = merge(vec![vec![block("x")], vec![block("y")]]).unwrap_err();
        assert!(e.contains("rank 2's array block 1"), "{e}");
    }
}
