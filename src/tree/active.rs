//! The particles active on a substep (individual timesteps) as the passes see them: a mask over
//! particles and, per tree node, whether any particle below it is active, so that the density
//! and force passes skip whole leaves and the gravity walk skips whole target subtrees with
//! nothing to update. With the global timestep no set is passed and every pass does everything.

use super::Tree;
use rayon::prelude::*;

#[derive(Default, Clone, Debug)]
pub struct ActiveSet {
    /// Per particle: its step ends now (and it is live gas).
    pub mask: Vec<bool>,
    /// Per tree node: some particle below it is active.
    pub node: Vec<bool>,
    /// Active particles.
    pub count: usize,
    /// Their indices, ascending (for the loops that touch the active particles alone).
    pub list: Vec<u32>,
    /// The tree leaves holding any of them, in the tree's leaf order (what the density and
    /// force passes share among the threads).
    pub leaves: Vec<u32>,
}

impl ActiveSet {
    /// Mark the nodes of `tree` from `mask` (leaves from their particles, in parallel, then one
    /// backward sweep: children follow their parents in the node array), and list the active
    /// particles from the marked leaves alone (the leaves' ranges ascend with their order, so
    /// the list does).
    pub fn mark_nodes(&mut self, tree: &Tree) {
        let nodes = &tree.nodes;
        self.node.clear();
        self.node.resize(nodes.len(), false);
        {
            let mask = &self.mask;
            let flag = crate::parallel::DisjointSlice::new(&mut self.node);
            tree.leaves.par_iter().with_min_len(64).for_each(|&k| {
                let nd = &nodes[k as usize];
                let r = nd.start as usize..(nd.start + nd.count) as usize;
                // SAFETY: each leaf index appears once in the tree's leaf list
                unsafe { flag.set(k as usize, mask[r].iter().any(|&a| a)) };
            });
        }
        self.leaves.clear();
        self.leaves.extend(
            tree.leaves
                .iter()
                .copied()
                .filter(|&k| self.node[k as usize]),
        );
        flag_parents(&mut self.node, nodes);
        self.list.clear();
        for &k in &self.leaves {
            let nd = &nodes[k as usize];
            let r = nd.start..nd.start + nd.count;
            debug_assert!(self.list.last().is_none_or(|&l| l < nd.start));
            self.list.extend(r.filter(|&i| self.mask[i as usize]));
        }
        self.count = self.list.len();
    }

    /// This set's particles within `range` (a run of whole leaves), into `out`: the mask, the
    /// list, the leaves and the node flags, in time proportional to this set's particles and
    /// the tree's nodes, not to all particles (a rank's share of a substep: src/ranks.rs).
    pub fn restrict(&self, tree: &Tree, range: std::ops::Range<usize>, out: &mut ActiveSet) {
        let n = self.mask.len();
        if out.mask.len() == n {
            // clear what the last share set
            for &i in &out.list {
                out.mask[i as usize] = false;
            }
        } else {
            out.mask.clear();
            out.mask.resize(n, false);
        }
        let (lo, hi) = (range.start as u32, range.end as u32);
        let a = self.list.partition_point(|&i| i < lo);
        let b = self.list.partition_point(|&i| i < hi);
        out.list.clear();
        out.list.extend_from_slice(&self.list[a..b]);
        for &i in &out.list {
            out.mask[i as usize] = true;
        }
        out.count = out.list.len();
        out.leaves.clear();
        out.leaves.extend(self.leaves.iter().copied().filter(|&k| {
            let s = tree.nodes[k as usize].start;
            s >= lo && s < hi
        }));
        let nodes = &tree.nodes;
        out.node.clear();
        out.node.resize(nodes.len(), false);
        for &k in &out.leaves {
            out.node[k as usize] = true;
        }
        flag_parents(&mut out.node, nodes);
    }

    #[inline]
    pub fn has(&self, i: usize) -> bool {
        self.mask[i]
    }

    #[inline]
    pub fn node_has(&self, k: usize) -> bool {
        self.node[k]
    }
}

/// Flag every inner node with a flagged child, from the leaves' flags (one backward sweep:
/// children follow their parents in the node array).
fn flag_parents(node: &mut [bool], nodes: &[super::Node]) {
    for k in (0..nodes.len()).rev() {
        if !nodes[k].is_leaf() {
            node[k] = node[k + 1] || node[nodes[k].right as usize];
        }
    }
}

/// The leaves a pass works on: those holding active particles, or all.
pub fn leaves<'a>(tree: &'a Tree, active: Option<&'a ActiveSet>) -> &'a [u32] {
    active.map_or(&tree.leaves, |a| &a.leaves)
}

/// The box a pass gathers neighbours around for one leaf: the leaf's own (centre, half-widths,
/// h_max) without a set, else that of the leaf's active particles alone — one active particle
/// in a leaf of 24 then searches around itself, not around the whole leaf.
pub fn leaf_box(
    active: Option<&ActiveSet>,
    nd: &super::Node,
    pos: &[crate::particles::V3],
    h: &[f64],
) -> ([f64; 3], [f64; 3], f64) {
    let Some(a) = active else {
        return (nd.centre(), nd.half(), nd.hmax);
    };
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut hmax: f64 = 0.0;
    for i in nd.start as usize..(nd.start + nd.count) as usize {
        if a.mask[i] {
            for d in 0..3 {
                lo[d] = lo[d].min(pos[i][d]);
                hi[d] = hi[d].max(pos[i][d]);
            }
            hmax = hmax.max(h[i].abs());
        }
    }
    (
        std::array::from_fn(|d| 0.5 * (lo[d] + hi[d])),
        std::array::from_fn(|d| 0.5 * (hi[d] - lo[d])),
        hmax,
    )
}

/// Whether particle `i` / node `k` is to be updated: always without a set.
#[inline]
pub fn wants(active: Option<&ActiveSet>, i: usize) -> bool {
    active.is_none_or(|a| a.mask[i])
}

#[inline]
pub fn wants_node(active: Option<&ActiveSet>, k: usize) -> bool {
    active.is_none_or(|a| a.node[k])
}
