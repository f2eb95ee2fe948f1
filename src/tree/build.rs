//! Building the kd-tree: recursive median split along the longest axis of each node's bounding
//! box. The node array layout is fixed by the particle count alone (left child at k+1, right child
//! after the whole left subtree), so the parallel build writes disjoint slices and gives the same
//! tree whatever the thread count.

use crate::particles::V3;

/// Most particles in a leaf.
pub const LEAF_SIZE: usize = 24;
/// Subtrees larger than this are built in parallel.
const PAR_THRESHOLD: usize = 8192;

#[derive(Clone, Copy, Debug, Default)]
pub struct Node {
    /// Bounding box of the node's particles.
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    /// The node's particles are `start .. start + count` (after reordering).
    pub start: u32,
    pub count: u32,
    /// Index of the right child; 0 for a leaf (the left child is always `self + 1`).
    pub right: u32,
    /// Largest smoothing length in the node (set by [`Tree::refit`]).
    pub hmax: f64,
}

impl Node {
    pub fn is_leaf(&self) -> bool {
        self.right == 0
    }
    pub fn centre(&self) -> [f64; 3] {
        [
            0.5 * (self.lo[0] + self.hi[0]),
            0.5 * (self.lo[1] + self.hi[1]),
            0.5 * (self.lo[2] + self.hi[2]),
        ]
    }
    pub fn half(&self) -> [f64; 3] {
        [
            0.5 * (self.hi[0] - self.lo[0]),
            0.5 * (self.hi[1] - self.lo[1]),
            0.5 * (self.hi[2] - self.lo[2]),
        ]
    }
}

#[derive(Clone, Debug, Default)]
pub struct Tree {
    pub nodes: Vec<Node>,
    /// Leaf node indices in particle order.
    pub leaves: Vec<u32>,
}

/// Number of nodes of a subtree of `n` particles.
pub(crate) fn node_count(n: usize) -> usize {
    if n <= LEAF_SIZE {
        1
    } else {
        1 + node_count(n / 2) + node_count(n - n / 2)
    }
}

fn bbox(pos: &[V3], idx: &[u32]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &i in idx {
        let p = &pos[i as usize];
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Build the subtree of the particles `idx` (indices into `pos`) into `nodes` (its slice of
/// the node array, whose first entry is node `base`, its particles from `start`), permuting
/// `idx` into tree order. A pure function of the positions and of the indices' values: ties
/// are broken by index, and each leaf's particles are put in ascending index order (the order
/// a partial sort leaves them in depends on how they came in; a canonical one lets a build
/// from the same particles held in another order, as across ranks, give the same tree).
pub(crate) fn build_rec(
    pos: &[V3],
    idx: &mut [u32],
    nodes: &mut [Node],
    start: usize,
    base: usize,
) {
    let n = idx.len();
    let (lo, hi) = bbox(pos, idx);
    if n <= LEAF_SIZE {
        idx.sort_unstable();
        nodes[0] = Node {
            lo,
            hi,
            start: start as u32,
            count: n as u32,
            right: 0,
            hmax: 0.0,
        };
        return;
    }
    let mut axis = 0;
    for k in 1..3 {
        if hi[k] - lo[k] > hi[axis] - lo[axis] {
            axis = k;
        }
    }
    let mid = n / 2;
    // ties broken by index so the split is a pure function of the input
    idx.select_nth_unstable_by(mid, |&a, &b| {
        pos[a as usize][axis]
            .total_cmp(&pos[b as usize][axis])
            .then(a.cmp(&b))
    });
    let nleft = node_count(mid);
    nodes[0] = Node {
        lo,
        hi,
        start: start as u32,
        count: n as u32,
        right: (base + 1 + nleft) as u32,
        hmax: 0.0,
    };
    let (_, rest) = nodes.split_at_mut(1);
    let (lnodes, rnodes) = rest.split_at_mut(nleft);
    let (lidx, ridx) = idx.split_at_mut(mid);
    if n > PAR_THRESHOLD {
        rayon::join(
            || build_rec(pos, lidx, lnodes, start, base + 1),
            || build_rec(pos, ridx, rnodes, start + mid, base + 1 + nleft),
        );
    } else {
        build_rec(pos, lidx, lnodes, start, base + 1);
        build_rec(pos, ridx, rnodes, start + mid, base + 1 + nleft);
    }
}

impl Tree {
    /// Build a tree over `pos`; returns the tree and the permutation `order` such that the
    /// particle that belongs at index k is the old particle `order[k]`.
    pub fn build(pos: &[V3]) -> (Tree, Vec<u32>) {
        let n = pos.len();
        let mut order: Vec<u32> = (0..n as u32).collect();
        if n == 0 {
            return (Tree::default(), order);
        }
        let mut nodes = vec![Node::default(); node_count(n)];
        build_rec(pos, &mut order, &mut nodes, 0, 0);
        let leaves = nodes
            .iter()
            .enumerate()
            .filter(|(_, nd)| nd.is_leaf())
            .map(|(k, _)| k as u32)
            .collect();
        (Tree { nodes, leaves }, order)
    }

    /// [`Tree::refit`] after only the particles of `set` changed h (their positions as at the
    /// last refit): h_max of the leaves holding them and of those leaves' ancestors.
    pub fn refit_h(&mut self, h: &[f64], set: &super::ActiveSet) {
        let nodes = &mut self.nodes;
        for &k in &self.leaves {
            let k = k as usize;
            if set.node_has(k) {
                let nd = &mut nodes[k];
                let r = nd.start as usize..(nd.start + nd.count) as usize;
                nd.hmax = h[r].iter().fold(0.0, |m: f64, x| m.max(x.abs()));
            }
        }
        for k in (0..nodes.len()).rev() {
            if !nodes[k].is_leaf() && set.node_has(k) {
                let (l, r) = (nodes[k + 1].hmax, nodes[nodes[k].right as usize].hmax);
                nodes[k].hmax = l.max(r);
            }
        }
    }

    /// Recompute every node's bounding box and h_max from the (reordered) particles, keeping the
    /// topology. A node's subtree is the run of nodes from it to its rightmost leaf (pre-order),
    /// so the two children's subtrees are disjoint slices, fitted in parallel above a few
    /// thousand particles and then joined at their parent (min and max: the same boxes
    /// whatever the split).
    pub fn refit(&mut self, pos: &[V3], h: &[f64]) {
        if !self.nodes.is_empty() {
            fit_subtree(&mut self.nodes, 0, 0, pos, h);
        }
    }
}

/// Particles above which a subtree's two halves are refitted in parallel.
const REFIT_SPLIT: u32 = 4096;

/// [`Tree::refit`] of the subtree whose nodes are `sub` (its root first, at index `base` of the
/// whole array; its particle `k` at `pos[k - first]`, `h[k - first]`: a rank's own subtree of
/// the distributed tree, src/domains/local.rs).
pub(crate) fn fit_subtree(sub: &mut [Node], base: usize, first: usize, pos: &[V3], h: &[f64]) {
    let (root, rest) = sub.split_first_mut().expect("a subtree holds its root");
    if root.is_leaf() {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        let mut hmax: f64 = 0.0;
        // (plain comparisons, one instruction each where f64::min costs four; a NaN is
        // passed over by both alike)
        let a = root.start as usize - first;
        for i in a..a + root.count as usize {
            let p = &pos[i];
            for d in 0..3 {
                lo[d] = if p[d] < lo[d] { p[d] } else { lo[d] };
                hi[d] = if p[d] > hi[d] { p[d] } else { hi[d] };
            }
            let ha = h[i].abs();
            hmax = if ha > hmax { ha } else { hmax };
        }
        (root.lo, root.hi, root.hmax) = (lo, hi, hmax);
        return;
    }
    // the left subtree is base + 1 .. right, the right one right ..
    let right = root.right as usize;
    let (l, r) = rest.split_at_mut(right - base - 1);
    if root.count > REFIT_SPLIT {
        rayon::join(
            || fit_subtree(l, base + 1, first, pos, h),
            || fit_subtree(r, right, first, pos, h),
        );
    } else {
        fit_subtree(l, base + 1, first, pos, h);
        fit_subtree(r, right, first, pos, h);
    }
    let (l, r) = (&l[0], &r[0]);
    for d in 0..3 {
        root.lo[d] = l.lo[d].min(r.lo[d]);
        root.hi[d] = l.hi[d].max(r.hi[d]);
    }
    root.hmax = l.hmax.max(r.hmax);
}
