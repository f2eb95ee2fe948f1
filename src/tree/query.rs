//! Neighbour-candidate queries: every particle whose node box lies within a radius of a query box
//! (optionally widened by the node's own R h_max, R the kernel's support radius: 2 for the
//! cubic, 3 for the quintic; for the symmetric force pass). Candidates are
//! then filtered by exact distance in the density and force loops.

use super::{Node, Tree};
use crate::boundary::Domain;

/// Squared gap between two axis-aligned boxes given by centre and half-width, with the minimum
/// image along periodic axes.
#[inline]
pub fn box_gap2(dom: &Domain, ca: &[f64; 3], ha: &[f64; 3], cb: &[f64; 3], hb: &[f64; 3]) -> f64 {
    box_gap2_with(&periods(dom), ca, ha, cb, hb)
}

/// Each axis's period: the box length along a periodic axis, ∞ along an open one.
#[inline]
fn periods(dom: &Domain) -> [f64; 3] {
    std::array::from_fn(|k| {
        if dom.periodic[k] {
            dom.max[k] - dom.min[k]
        } else {
            f64::INFINITY
        }
    })
}

/// [`box_gap2`] with the periods at hand. For |Δc| ≤ 3L/2 (centres in the box, or a point
/// just outside it) the nearest image is |L − |Δc|| away when that is closer (a select, no
/// division; along an open axis ∞ − |Δc| never is): the walk's hottest test.
#[inline(always)]
fn box_gap2_with(l: &[f64; 3], ca: &[f64; 3], ha: &[f64; 3], cb: &[f64; 3], hb: &[f64; 3]) -> f64 {
    let mut g2 = 0.0;
    for k in 0..3 {
        let dc = (ca[k] - cb[k]).abs();
        let dc = dc.min((l[k] - dc).abs());
        // (a gap of 0 adds +0.0, which leaves the sum as it was)
        let gap = (dc - ha[k] - hb[k]).max(0.0);
        g2 += gap * gap;
    }
    g2
}

/// Append to `out` the particles of every leaf within `radius` of the box (centre `c`,
/// half-widths `hw`); with `node_h_factor` > 0, a node is also opened when it lies within
/// `node_h_factor` × h_max of the box (its particles' kernels may reach into the box).
/// `stack` is caller-owned scratch.
#[allow(clippy::too_many_arguments)]
pub fn candidates(
    tree: &Tree,
    dom: &Domain,
    c: &[f64; 3],
    hw: &[f64; 3],
    radius: f64,
    node_h_factor: f64,
    stack: &mut Vec<u32>,
    out: &mut Vec<u32>,
) {
    out.clear();
    if tree.nodes.is_empty() {
        return;
    }
    stack.clear();
    stack.push(0);
    let l = periods(dom);
    while let Some(k) = stack.pop() {
        let nd: &Node = &tree.nodes[k as usize];
        let r = radius.max(node_h_factor * nd.hmax);
        if box_gap2_with(&l, c, hw, &nd.centre(), &nd.half()) >= r * r {
            continue;
        }
        if nd.is_leaf() {
            out.extend(nd.start..nd.start + nd.count);
        } else {
            // right pushed first so the left subtree comes out first: candidate order is fixed
            stack.push(nd.right);
            stack.push(k + 1);
        }
    }
}

/// Squared distance from a point (given relative to a box centre) to the box of half-widths `hw`.
#[inline]
pub fn point_box_gap2(d: &[f64; 3], hw: &[f64; 3]) -> f64 {
    let mut g2 = 0.0;
    for k in 0..3 {
        // (a gap of 0 adds +0.0, which leaves the sum as it was: no branch)
        let g = (d[k].abs() - hw[k]).max(0.0);
        g2 += g * g;
    }
    g2
}
