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

/// A leaf's moments from its particles (accreted ones, h ≤ 0, left out). The centre of mass
/// is summed particle by particle; the second and third moments four particles at a time, one
/// a lane (each lane's sums in particle order, the lanes added in a fixed order), only their
/// 6 + 10 distinct entries. The individual integrator builds the moments of all N particles on
/// every substep, the largest O(N) item of a sparse one. r_max is the root of the largest
/// squared distance (√ is monotonic and correctly rounded: the same bits as the largest
/// root).
fn leaf(tree: &Tree, p: &Particles, k: usize) -> Moments {
    let nd = &tree.nodes[k];
    let range = nd.start as usize..(nd.start + nd.count) as usize;
    let o = range.start;
    let (pos, h, it) = (&p.pos[range.clone()], &p.h[range.clone()], &p.itype[range]);
    // (accreted: no mass; a leaf of one particle type, the usual case, reads its mass once)
    let t0 = it.first().copied().unwrap_or(0);
    let one = it.iter().fold(true, |a, &t| a & (t == t0));
    let m0 = if it.is_empty() { 0.0 } else { p.mass(o) };
    let mass = |j: usize| {
        let m = if one { m0 } else { p.mass(o + j) };
        if h[j] > 0.0 { m } else { 0.0 }
    };
    // (an accreted particle adds +0 to each sum, which leaves it as it was)
    let mut m_sum = 0.0;
    let mut zs = [0.0; 3];
    for (j, x) in pos.iter().enumerate() {
        let m = mass(j);
        m_sum += m;
        for d in 0..3 {
            zs[d] += m * x[d];
        }
    }
    let z = if m_sum > 0.0 {
        zs.map(|z| z / m_sum)
    } else {
        nd.centre()
    };
    // Q_ab (ab = xx, xy, xz, yy, yz, zz) and O_abc (xxx, xxy, xxz, xyy, xyz, xzz, yyy, yyz,
    // yzz, zzz), lane l summing particles l, l + 4, …; the last four padded with massless
    // particles at the centre
    let mut q = [F4::default(); 6];
    let mut t = [F4::default(); 10];
    let mut r2 = F4::default();
    let n = pos.len();
    // four particles' offsets and masses, lane l particle j0 + l (a whole four read straight)
    let four = |j0: usize| -> ([F4; 3], F4) {
        if j0 + 4 <= n {
            let g = &pos[j0..j0 + 4];
            let x = [0, 1, 2].map(|a| F4::new([g[0][a], g[1][a], g[2][a], g[3][a]]) - z[a]);
            let m = F4::new([mass(j0), mass(j0 + 1), mass(j0 + 2), mass(j0 + 3)]);
            (x, m)
        } else {
            let at = |l: usize| pos.get(j0 + l).map_or(z, |x| [x[0], x[1], x[2]]);
            let x = [0, 1, 2].map(|a| F4::from_fn(|l| at(l)[a]) - z[a]);
            let m = F4::from_fn(|l| if j0 + l < n { mass(j0 + l) } else { 0.0 });
            (x, m)
        }
    };
    for j0 in (0..n).step_by(4) {
        let (x, m) = four(j0);
        let mx = [m * x[0], m * x[1], m * x[2]];
        let qq = [
            mx[0] * x[0],
            mx[0] * x[1],
            mx[0] * x[2],
            mx[1] * x[1],
            mx[1] * x[2],
            mx[2] * x[2],
        ];
        for (s, v) in q.iter_mut().zip(qq) {
            *s += v;
        }
        t[0] += qq[0] * x[0];
        t[1] += qq[0] * x[1];
        t[2] += qq[0] * x[2];
        t[3] += qq[1] * x[1];
        t[4] += qq[1] * x[2];
        t[5] += qq[2] * x[2];
        t[6] += qq[3] * x[1];
        t[7] += qq[3] * x[2];
        t[8] += qq[4] * x[2];
        t[9] += qq[5] * x[2];
        // (the massless lanes, padding or accreted, leave r_max alone)
        let d2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
        r2 = F4::splat(0.0).lt(m).select(r2.max(d2), r2);
    }
    let q = q.map(F4::sum);
    let t = t.map(F4::sum);
    // the symmetric tensors' entries from the distinct ones
    let qi = |a: usize, b: usize| q[[[0, 1, 2], [1, 3, 4], [2, 4, 5]][a][b]];
    let ti = |a: usize, b: usize, c: usize| {
        let mut i = [a, b, c];
        i.sort_unstable();
        t[match i {
            [0, 0, 0] => 0,
            [0, 0, 1] => 1,
            [0, 0, 2] => 2,
            [0, 1, 1] => 3,
            [0, 1, 2] => 4,
            [0, 2, 2] => 5,
            [1, 1, 1] => 6,
            [1, 1, 2] => 7,
            [1, 2, 2] => 8,
            _ => 9,
        }]
    };
    let r2 = r2.to_array();
    Moments {
        m: m_sum,
        z,
        q: std::array::from_fn(|a| std::array::from_fn(|b| qi(a, b))),
        o: std::array::from_fn(|a| std::array::from_fn(|s| ti(a, JK[s].0, JK[s].1))),
        rmax: r2[0].max(r2[1]).max(r2[2]).max(r2[3]).sqrt(),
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
