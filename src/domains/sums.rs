//! Sums over every rank's particles with the bits of the one-rank sum
//! ([`crate::parallel::det_sum`]): that sum is made of partial sums over fixed runs of
//! [`SUM_CHUNK`] consecutive particles (of the global order), added in order. Each rank makes
//! those of the runs that start among its particles; the values of a run's particles held by
//! the next ranks are sent to it first (at most one run a rank straddles its start). Every
//! rank then has every partial sum, in order, and totals them as the one-rank sum does.

use super::comm::{Collective, all_gather, as_bytes, from_bytes};
use crate::parallel::SUM_CHUNK;
use rayon::prelude::*;
use std::ops::Range;

/// The partial sums of [`crate::parallel::chunk_sums`] over the particles of all ranks, in
/// global order, to every rank: `ranges` are every rank's global ranges (in rank order,
/// contiguous from 0), `f(k)` this rank's own particle k's values. Collective.
pub fn chunk_sums_across<C: Collective, const K: usize>(
    c: &C,
    ranges: &[Range<u64>],
    f: impl Fn(usize) -> [f64; K] + Sync,
) -> Vec<[f64; K]> {
    let flat = sums_across(c, ranges, K, |k, out| out.copy_from_slice(&f(k)));
    flat.chunks_exact(K.max(1))
        .map(|v| std::array::from_fn(|k| v[k]))
        .collect()
}

/// [`chunk_sums_across`] of `width` values a particle (`f(k, out)` writes own particle k's
/// into `out`, zeroed first), each run's partial sums one after another. Collective.
pub fn sums_across<C: Collective>(
    c: &C,
    ranges: &[Range<u64>],
    width: usize,
    f: impl Fn(usize, &mut [f64]) + Sync,
) -> Vec<f64> {
    let own = ranges[c.rank()].clone();
    let chunk = SUM_CHUNK as u64;
    let values = |k: usize, out: &mut [f64]| {
        out.fill(0.0);
        f(k, out);
    };
    // the own part of each run that starts here, its particles' values added in order
    let starts: Vec<u64> = (own.start.next_multiple_of(chunk)..own.end)
        .step_by(SUM_CHUNK)
        .collect();
    let runs: Vec<Vec<f64>> = starts
        .par_iter()
        .map(|&s| {
            let mut acc = vec![0.0; width];
            let mut v = vec![0.0; width];
            for g in s..(s + chunk).min(own.end) {
                values((g - own.start) as usize, &mut v);
                for k in 0..width {
                    acc[k] += v[k];
                }
            }
            acc
        })
        .collect();
    sums_across_runs(c, ranges, width, values, runs)
}

/// [`sums_across`] where the caller has summed the own particles of each run that starts
/// among them already (`runs`, in order, each the sum of its own particles' values added one
/// after another from zero): `head(k, out)` gives the values of own particles k before the
/// first such run (for the previous rank's run), and the values the next ranks send for
/// this rank's last run are added to it after its own, one by one. The same bits as
/// [`sums_across`]. Collective.
pub fn sums_across_runs<C: Collective>(
    c: &C,
    ranges: &[Range<u64>],
    width: usize,
    head: impl Fn(usize, &mut [f64]),
    mut runs: Vec<Vec<f64>>,
) -> Vec<f64> {
    let me = c.rank();
    let own = ranges[me].clone();
    let chunk = SUM_CHUNK as u64;
    let owner = |g: u64| ranges.partition_point(|r| r.end <= g);
    let head_end = own.start.next_multiple_of(chunk).min(own.end);
    let mut send = vec![Vec::new(); c.size()];
    if head_end > own.start && !own.start.is_multiple_of(chunk) {
        let to = owner(own.start - own.start % chunk);
        let mut v = vec![0.0; (head_end - own.start) as usize * width];
        for (k, out) in v.chunks_exact_mut(width.max(1)).enumerate() {
            out.fill(0.0);
            head(k, out);
        }
        send[to] = as_bytes(&v).to_vec();
    }
    let got = c.all_to_all(&send);
    // what the next ranks sent (the tail of this rank's last run, in global order), added
    let first_run = own.start.next_multiple_of(chunk);
    assert_eq!(
        runs.len(),
        (first_run..own.end).step_by(SUM_CHUNK).count(),
        "a partial sum for each run that starts here"
    );
    if let Some(last) = runs.last_mut() {
        for b in got
            .iter()
            .enumerate()
            .filter(|&(q, _)| q != me)
            .map(|(_, b)| b)
        {
            for t in from_bytes::<f64>(b).chunks_exact(width.max(1)) {
                for k in 0..width {
                    last[k] += t[k];
                }
            }
        }
    }
    // every rank's, to every rank, in rank (and so global) order
    all_gather(c, &runs.concat())
}

#[cfg(test)]
mod tests {
    use super::super::comm::on_threads;
    use super::*;
    use crate::parallel::{chunk_sums, det_sum, det_sum3, total, total3};

    #[test]
    fn sums_across_ranks_have_the_one_rank_bits() {
        let n = 3 * SUM_CHUNK + 1234;
        let f = |g: usize| {
            let x = (g as f64 * 0.618_033_988_7).sin() * 10f64.powi((g % 13) as i32 - 6);
            [x, 1.0 / (1.0 + g as f64), x * x]
        };
        let whole = det_sum(n, |g| f(g)[0]);
        let whole3 = det_sum3(n, f);
        // even ranges; ranges smaller than a run; an empty one; one straddling two runs
        let cuts: [&[u64]; 4] = [
            &[0, n as u64 / 2, n as u64],
            &[0, 100, 200, 4000, 4100, n as u64],
            &[0, 5000, 5000, n as u64],
            &[0, 4095, 8193, n as u64],
        ];
        for cut in cuts {
            let ranges: Vec<Range<u64>> = cut.windows(2).map(|w| w[0]..w[1]).collect();
            let out = on_threads(ranges.len(), |c| {
                let first = ranges[c.rank()].start as usize;
                chunk_sums_across(c, &ranges, |k| f(first + k))
            });
            // and with the runs' own parts summed by the caller: the same partial sums
            let runs_out = on_threads(ranges.len(), |c| {
                let own = ranges[c.rank()].clone();
                let chunk = SUM_CHUNK as u64;
                let runs: Vec<Vec<f64>> = (own.start.next_multiple_of(chunk)..own.end)
                    .step_by(SUM_CHUNK)
                    .map(|s| {
                        let mut acc = vec![0.0; 3];
                        for g in s..(s + chunk).min(own.end) {
                            for (a, v) in acc.iter_mut().zip(f(g as usize)) {
                                *a += v;
                            }
                        }
                        acc
                    })
                    .collect();
                let first = own.start as usize;
                let head = |k: usize, out: &mut [f64]| out.copy_from_slice(&f(first + k));
                sums_across_runs(c, &ranges, 3, head, runs)
            });
            for (parts, flat) in out.iter().zip(&runs_out) {
                let got: Vec<u64> = flat.iter().map(|x| x.to_bits()).collect();
                let want: Vec<u64> = parts.iter().flatten().map(|x| x.to_bits()).collect();
                assert_eq!(got, want, "{cut:?}");
            }
            for parts in out {
                assert_eq!(parts.len(), chunk_sums(n, f).len());
                let one: Vec<[f64; 1]> = parts.iter().map(|p| [p[0]]).collect();
                assert_eq!(total(&one).to_bits(), whole.to_bits(), "{cut:?}");
                let t3 = total3(&parts);
                for k in 0..3 {
                    assert_eq!(t3[k].to_bits(), whole3[k].to_bits(), "{cut:?}");
                }
            }
        }
    }
}
