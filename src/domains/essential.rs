//! The locally essential part of the gravity tree for each domain: what it must receive from
//! the others so that its particles get the field the one-rank walk gives them. The walk
//! (`gravity::fmm`) pairs a target node A with a source node B and either takes B's
//! expansion (well separated), sums B's particles directly (two near leaves), or opens one of
//! them. Replaying its decisions for the targets of one domain — the same opening criterion,
//! so the same accuracy — names every source it touches. The tree's top — the nodes spanning
//! several domains, and their children, the roots of each domain's own subtrees — every rank
//! needs anyway (one all-gather of the domains' roots, from which the spanning nodes follow;
//! counted once in [`Essential::top`]); a far pair whose target is in the top is summed by
//! the rank holding its source, into the top's expansions, which are then summed over the
//! ranks (one reduction). Any other source held by another domain must be imported from it:
//! its moments (far) or its particles (near; leaves never span domains).

use super::owners;
use crate::gravity::moments::Moments;
use crate::gravity::walk::{Visit, decide, open};
use crate::tree::Tree;
use rayon::prelude::*;
use std::ops::Range;

/// What one domain imports for its gravity.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Essential {
    /// Nodes of other domains whose expansions its targets take.
    pub nodes: u64,
    /// Particles of other domains' leaves it sums directly.
    pub particles: u64,
    /// How many domains it receives from.
    pub partners: u64,
    /// Nodes of the tree's top: those spanning more than one domain, and their children (the
    /// same for every domain).
    pub top: u64,
}

/// What one domain must receive for its gravity: the nodes of other domains whose expansions
/// its targets take (`far`) and the leaves of other domains they sum directly (`near`), each
/// by node index, ascending.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Import {
    pub far: Vec<u32>,
    pub near: Vec<u32>,
}

/// The tree's top: the nodes spanning several domains, and their children (the roots of the
/// domains' own subtrees), flagged by node index.
pub fn top(tree: &Tree, ranges: &[Range<usize>]) -> Vec<bool> {
    let n = ranges.last().map_or(0, |r| r.end);
    let own = owners(ranges, n);
    let nodes = &tree.nodes;
    let mut in_top = vec![false; nodes.len()];
    // (a parent precedes its children)
    for k in 0..nodes.len() {
        if holder(tree, &own, k).is_none() {
            in_top[k] = true;
            in_top[k + 1] = true;
            in_top[nodes[k].right as usize] = true;
        }
    }
    in_top
}

/// The domain holding all of node k, or None where it spans several.
fn holder(tree: &Tree, own: &[u32], k: usize) -> Option<u32> {
    let nd = &tree.nodes[k];
    let (f, l) = (nd.start as usize, (nd.start + nd.count) as usize - 1);
    (own[f] == own[l]).then_some(own[f])
}

/// Each domain's locally essential import. `tree` and `mom` as the walk uses them, `theta`
/// its opening angle, `ranges` the domains (covering the particles in order).
pub fn imports(tree: &Tree, mom: &[Moments], theta: f64, ranges: &[Range<usize>]) -> Vec<Import> {
    let n = ranges.last().map_or(0, |r| r.end);
    let own = owners(ranges, n);
    let nodes = &tree.nodes;
    if nodes.is_empty() {
        return vec![Import::default(); ranges.len()];
    }
    let in_top = top(tree, ranges);
    let theta2 = theta * theta;
    ranges
        .par_iter()
        .enumerate()
        .map(|(q, d)| {
            let q = q as u32;
            let mut far = vec![false; nodes.len()];
            let mut near = vec![false; nodes.len()];
            let mut stack = vec![(0u32, 0u32)];
            while let Some((a, b)) = stack.pop() {
                let na = &nodes[a as usize];
                let (s, e) = (na.start as usize, (na.start + na.count) as usize);
                if e <= d.start || s >= d.end {
                    continue; // not one of this domain's targets
                }
                let remote = holder(tree, &own, b as usize).is_some_and(|o| o != q);
                match decide(tree, mom, theta2, a, b) {
                    Visit::Skip => {}
                    // a far pair with a target in the top is summed where its source is
                    // held, into the top's expansions that are then reduced over the ranks
                    Visit::Far if in_top[a as usize] => {}
                    Visit::Far => far[b as usize] |= remote && !in_top[b as usize],
                    Visit::Near => near[b as usize] |= remote,
                    split => open(tree, split, (a, b), &mut stack),
                }
            }
            let list = |f: Vec<bool>| {
                f.iter()
                    .enumerate()
                    .filter(|(_, x)| **x)
                    .map(|(k, _)| k as u32)
                    .collect()
            };
            Import {
                far: list(far),
                near: list(near),
            }
        })
        .collect()
}

/// Each domain's locally essential import, counted from [`imports`].
pub fn count(tree: &Tree, mom: &[Moments], theta: f64, ranges: &[Range<usize>]) -> Vec<Essential> {
    let n = ranges.last().map_or(0, |r| r.end);
    let own = owners(ranges, n);
    let top = top(tree, ranges).iter().filter(|&&t| t).count() as u64;
    imports(tree, mom, theta, ranges)
        .iter()
        .map(|im| {
            let mut from = vec![false; ranges.len()];
            for &k in im.far.iter().chain(&im.near) {
                from[own[tree.nodes[k as usize].start as usize] as usize] = true;
            }
            Essential {
                nodes: im.far.len() as u64,
                particles: im
                    .near
                    .iter()
                    .map(|&k| tree.nodes[k as usize].count as u64)
                    .sum(),
                partners: from.iter().filter(|&&f| f).count() as u64,
                top,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domains::{even_cuts, split_leaves};
    use crate::particles::{Particles, V3};
    use crate::rng::XorShift;

    fn cloud(n: usize) -> (Particles, Tree) {
        let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
        let mut p = Particles::default();
        p.massoftype[0] = 1.0 / n as f64;
        for _ in 0..n {
            let x = V3::new(rng.next_f64(), rng.next_f64(), rng.next_f64());
            p.push(x, V3::zeros(), 0.05, crate::particles::IGAS);
        }
        let (tree, order) = Tree::build(&p.pos);
        p.permute(&order);
        (p, tree)
    }

    #[test]
    fn one_domain_imports_nothing_and_more_domains_import_a_part() {
        let (p, tree) = cloud(20_000);
        let mom = crate::gravity::moments::build(&tree, &p);
        let w = vec![1.0; tree.leaves.len()];
        let one = count(
            &tree,
            &mom,
            0.5,
            &split_leaves(&tree, p.len(), &w, &even_cuts(1)),
        );
        assert_eq!(one[0], Essential::default());
        for r in [2, 8] {
            let ranges = split_leaves(&tree, p.len(), &w, &even_cuts(r));
            let need = count(&tree, &mom, 0.5, &ranges);
            for (q, e) in need.iter().enumerate() {
                assert!(
                    e.top > 0 && e.partners >= 1 && (e.partners as usize) < r,
                    "{r} {q}: {e:?}"
                );
                // some remote particles summed directly, never all of the others
                let others = (p.len() - ranges[q].len()) as u64;
                assert!(e.particles > 0 && e.particles < others, "{r} {q}: {e:?}");
                assert!(e.nodes > 0, "{r} {q}: {e:?}");
            }
        }
        // a wider opening angle needs fewer remote particles
        let ranges = split_leaves(&tree, p.len(), &w, &even_cuts(8));
        let tight: u64 = count(&tree, &mom, 0.3, &ranges)
            .iter()
            .map(|e| e.particles)
            .sum();
        let loose: u64 = count(&tree, &mom, 0.8, &ranges)
            .iter()
            .map(|e| e.particles)
            .sum();
        assert!(loose < tight, "{loose} {tight}");
    }
}
