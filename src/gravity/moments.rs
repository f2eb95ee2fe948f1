//! Node moments for the gravity tree: mass, centre of mass, second and third moments
//! Q = Σ m (x−z)(x−z), O = Σ m (x−z)(x−z)(x−z) (traceful; only the traceless parts act) and the
//! radius r_max enclosing the node's particles about its centre of mass. Built bottom-up over
//! the kd-tree with the parallel-axis theorem. They depend on the positions alone (h only marks
//! the accreted particles), so they can be built beside the density pass.

use crate::lanes::F4;
use crate::particles::Particles;
use crate::tree::Tree;
use rayon::prelude::*;

#[derive(Clone, Copy, Debug, Default)]
pub struct Moments {
    pub m: f64,
    pub z: [f64; 3],
    pub q: [[f64; 3]; 3],
    /// Third moment O_ijk = Σ m (x−z)_i (x−z)_j (x−z)_k, symmetric, so held as `o[i][s]` for
    /// the six pairs (j, k) = [`JK`]\[s] with j ≤ k: the entries the field expansion reads.
    pub o: [[f64; 6]; 3],
    pub rmax: f64,
}

/// The index pairs (j, k), j ≤ k, of the third moment's stored entries `o[i][s]`.
pub const JK: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

/// The moments of every node: leaves from their particles, the others from their children.
/// Below the top of the tree (nodes holding more than 1/256 of the particles, as the walk's
/// tasks) each subtree is one parallel task — its nodes are contiguous in the pre-order array
/// —, then the top, serially; every node's moments are the same whatever the split.
pub fn build(tree: &Tree, p: &Particles) -> Vec<Moments> {
    let mut mom = Vec::new();
    build_into(tree, p, &mut mom);
    mom
}

/// [`build`] into `mom`, reusing its storage (every entry is overwritten): the individual
/// integrator builds the moments on every substep.
pub fn build_into(tree: &Tree, p: &Particles, mom: &mut Vec<Moments>) {
    let nn = tree.nodes.len();
    mom.resize(nn, Moments::default());
    if nn == 0 {
        return;
    }
    let small = (p.len() / 256).max(crate::tree::LEAF_SIZE) as u32;
    // the subtree roots, ascending: the first nodes (pre-order) holding at most `small`
    let mut roots: Vec<(usize, usize)> = Vec::new();
    let mut stack = vec![0usize];
    while let Some(k) = stack.pop() {
        let nd = &tree.nodes[k];
        if nd.count <= small || nd.is_leaf() {
            let mut last = k;
            while !tree.nodes[last].is_leaf() {
                last = tree.nodes[last].right as usize;
            }
            roots.push((k, last));
        } else {
            stack.push(nd.right as usize);
            stack.push(k + 1);
        }
    }
    // disjoint slices of the array, one per subtree
    let mut parts: Vec<(usize, &mut [Moments])> = Vec::with_capacity(roots.len());
    let mut rest: &mut [Moments] = mom;
    let mut at = 0;
    for &(root, last) in &roots {
        let (_, tail) = rest.split_at_mut(root - at);
        let (sub, tail) = tail.split_at_mut(last + 1 - root);
        parts.push((root, sub));
        rest = tail;
        at = last + 1;
    }
    parts.par_iter_mut().for_each(|(root, sub)| {
        let root = *root;
        for k in (root..root + sub.len()).rev() {
            let nd = &tree.nodes[k];
            sub[k - root] = if nd.is_leaf() {
                leaf(tree, p, k)
            } else {
                let r = nd.right as usize;
                combine(tree, k, &sub[k + 1 - root], &sub[r - root])
            };
        }
    });
    // the top (the nodes outside the subtrees), children after parents: one backward sweep
    for k in (0..nn).rev() {
        let nd = &tree.nodes[k];
        if nd.count > small && !nd.is_leaf() {
            let r = tree.nodes[k].right as usize;
            mom[k] = combine(tree, k, &mom[k + 1], &mom[r]);
        }
    }
}

/// A leaf's moments from its particles (accreted ones, h ≤ 0, left out). The sums run over
/// the leaf's slices of the arrays into locals (which stay in registers), and r_max is the
/// root of the largest squared distance (√ is monotonic and correctly rounded: the same bits
/// as the largest root, for one root a leaf instead of one a particle).
fn leaf(tree: &Tree, p: &Particles, k: usize) -> Moments {
    let nd = &tree.nodes[k];
    let range = nd.start as usize..(nd.start + nd.count) as usize;
    let o = range.start;
    let (pos, h) = (&p.pos[range.clone()], &p.h[range]);
    let mass = |j: usize| p.mass(o + j);
    let mut m_sum = 0.0;
    let mut zs = [0.0; 3];
    for j in 0..pos.len() {
        if h[j] <= 0.0 {
            continue;
        }
        let m = mass(j);
        m_sum += m;
        for d in 0..3 {
            zs[d] += m * pos[j][d];
        }
    }
    let z = if m_sum > 0.0 {
        zs.map(|z| z / m_sum)
    } else {
        nd.centre()
    };
    // per row a of the second moment, four lanes (the fourth idle): q_ab, then o_abb, then
    // (o_a01, o_a02, o_a12), each lane the scalar form's sum (q_ab += (m d_a) d_b,
    // o_abc += q-term × d_c) in the same order
    let mut q = [F4::default(); 3];
    let mut o_diag = [F4::default(); 3];
    let mut o_off = [F4::default(); 3];
    let mut r2max: f64 = 0.0;
    let zl = F4::new([z[0], z[1], z[2], 0.0]);
    for j in 0..pos.len() {
        if h[j] <= 0.0 {
            continue;
        }
        let m = mass(j);
        let dl = F4::new([pos[j][0], pos[j][1], pos[j][2], 0.0]) - zl;
        let d = dl.to_array();
        // the off-diagonal partners d_b of (o_a01, o_a02, o_a12)
        let d_off = F4::new([d[1], d[2], d[2], 0.0]);
        for a in 0..3 {
            // t_ab = (m d_a) d_b
            let t = F4::splat(m * d[a]) * dl;
            q[a] += t;
            o_diag[a] += t * dl;
            let ta = t.to_array();
            o_off[a] += F4::new([ta[0], ta[0], ta[1], 0.0]) * d_off;
        }
        r2max = r2max.max(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    }
    let row = |a: usize| {
        let (q, dg, of) = (q[a].to_array(), o_diag[a].to_array(), o_off[a].to_array());
        (
            [q[0], q[1], q[2]],
            [dg[0], dg[1], dg[2], of[0], of[1], of[2]],
        )
    };
    let rows = [row(0), row(1), row(2)];
    Moments {
        m: m_sum,
        z,
        q: rows.map(|r| r.0),
        o: rows.map(|r| r.1),
        rmax: r2max.sqrt(),
    }
}

/// An internal node's moments from its children's (the parallel-axis theorem).
fn combine(tree: &Tree, k: usize, l: &Moments, r: &Moments) -> Moments {
    combine_at(tree.nodes[k].centre(), l, r)
}

/// [`combine`] for a node whose box has centre `centre` (where the moments' centre goes when
/// the node holds no mass).
pub fn combine_at(centre: [f64; 3], l: &Moments, r: &Moments) -> Moments {
    let mut mm = Moments {
        m: l.m + r.m,
        ..Default::default()
    };
    if mm.m > 0.0 {
        for d in 0..3 {
            mm.z[d] = (l.m * l.z[d] + r.m * r.z[d]) / mm.m;
        }
    } else {
        mm.z = centre;
    }
    for c in [l, r] {
        if c.m == 0.0 {
            continue;
        }
        let d = [c.z[0] - mm.z[0], c.z[1] - mm.z[1], c.z[2] - mm.z[2]];
        // parallel-axis theorem for the second and third moments
        for a in 0..3 {
            for b in 0..3 {
                mm.q[a][b] += c.q[a][b] + c.m * d[a] * d[b];
            }
            for (s, &(b, e)) in JK.iter().enumerate() {
                mm.o[a][s] += c.o[a][s]
                    + c.q[a][b] * d[e]
                    + c.q[a][e] * d[b]
                    + c.q[b][e] * d[a]
                    + c.m * d[a] * d[b] * d[e];
            }
        }
        mm.rmax = mm
            .rmax
            .max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() + c.rmax);
    }
    mm
}
