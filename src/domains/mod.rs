//! The domains of a decomposition into R ranks, and what each domain needs from the others
//! (issue 18). A domain is a run of consecutive leaves of the kd-tree — a contiguous range of
//! particles, since the particles are held in tree order — cut so that the domains' weights
//! (particles to update, weighted by their neighbour counts) are even: the split the several-
//! rank run uses today ([`crate::ranks::Ranks::split`]). Here, on a real state, is what a
//! distributed-memory run would exchange with that split: each domain's import lists — the
//! hydro halo ([`halo::imports`]) and the gravity tree's locally essential part
//! ([`essential::imports`]) — and their counts, the input of the scaling model
//! (`examples/rank_model.rs`). The lists are the plan of the exchanges to come.

pub mod check;
pub mod comm;
pub mod essential;
pub mod files;
pub mod gravity;
pub mod halo;
pub mod local;
pub mod sums;
pub mod tree;

use crate::tree::Tree;
use std::ops::Range;

/// Cut the leaves of `tree` (weights `w`, one per leaf, in leaf order) into `cuts.len() − 1`
/// runs: domain q starts at the first leaf where the running weight passes `cuts[q]` of the
/// total (`cuts` ascending from 0 to 1). Returns each domain's particle range (`n` particles).
pub fn split_leaves(tree: &Tree, n: usize, w: &[f64], cuts: &[f64]) -> Vec<Range<usize>> {
    let r = cuts.len() - 1;
    debug_assert_eq!(w.len(), tree.leaves.len());
    let leaves = &tree.leaves;
    let total: f64 = w.iter().sum();
    // the first leaf of each domain: where the running total passes k × total / R
    let mut first = vec![0usize; r + 1];
    first[r] = leaves.len();
    let mut acc = 0.0;
    let mut k = 1;
    for (l, &wl) in w.iter().enumerate() {
        while k < r && acc >= total * cuts[k] {
            first[k] = l;
            k += 1;
        }
        acc += wl;
    }
    while k < r {
        first[k] = leaves.len();
        k += 1;
    }
    let start = |l: usize| {
        if l >= leaves.len() {
            n
        } else {
            tree.nodes[leaves[l] as usize].start as usize
        }
    };
    (0..r)
        .map(|q| start(first[q])..start(first[q + 1]))
        .collect()
}

/// Even cuts for `r` domains: 0, 1/r, …, 1.
pub fn even_cuts(r: usize) -> Vec<f64> {
    (0..=r).map(|q| q as f64 / r as f64).collect()
}

/// The domain of each particle, from the domains' ranges (which cover 0..n in order).
pub fn owners(ranges: &[Range<usize>], n: usize) -> Vec<u32> {
    let mut own = vec![0u32; n];
    for (q, r) in ranges.iter().enumerate() {
        own[r.clone()].fill(q as u32);
    }
    own
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::V3;

    #[test]
    fn leaves_are_cut_into_contiguous_ranges_covering_every_particle() {
        let n = 5000;
        let mut rng = crate::rng::XorShift(0x2545_F491_4F6C_DD1D);
        let pos: Vec<V3> = (0..n)
            .map(|_| V3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()))
            .collect();
        let (tree, _) = Tree::build(&pos);
        let w = vec![1.0; tree.leaves.len()];
        for r in [1, 2, 3, 7, 64] {
            let ranges = split_leaves(&tree, n, &w, &even_cuts(r));
            assert_eq!(ranges.len(), r);
            assert_eq!(ranges[0].start, 0);
            assert_eq!(ranges[r - 1].end, n);
            for q in 1..r {
                assert_eq!(ranges[q - 1].end, ranges[q].start);
            }
            let sizes: Vec<usize> = ranges.iter().map(|x| x.len()).collect();
            let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
            // whole leaves of at most LEAF_SIZE particles: even to within two leaves
            assert!(hi - lo <= 2 * crate::tree::LEAF_SIZE, "{r}: {sizes:?}");
        }
    }
}
