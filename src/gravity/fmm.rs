//! Tree self-gravity by a fast multipole method with mutual cell–cell interactions (Dehnen 2000,
//! 2002; as Phantom's tree gravity). A dual tree walk pairs nodes A, B: well separated pairs
//! ((r_max,A + r_max,B) < θ R and no kernel overlap) exchange a Taylor expansion of the field,
//! truncated at total order 4 (potential) in the offsets from both centres of mass — monopole,
//! quadrupole and octupole of the source, third order in the target — so the force of A on B is
//! exactly minus that of B on A and linear momentum is conserved to round-off; other pairs of
//! leaves are summed directly. The expansions are passed down the tree and evaluated at each
//! particle. Everything here is plain 1/r²; the kernel softening of pairs closer than
//! 2 max(h_a, h_b) is a separate, antisymmetric pair correction (as Phantom adds its softening in
//! the SPH neighbour loop), so the walk needs no knowledge of h.
//!
//! The walk is over ordered pairs (target A, source B) with a mirror-symmetric opening rule, so
//! (A, B) and (B, A) are filed alike. It runs target by target, top down: each target node takes
//! the sources its parent handed it, keeps those it meets itself (far: into its expansion; near,
//! at a leaf: summed particle by particle) and hands the rest to its children, whose subtrees
//! are then walked in parallel. So the walk's parallel grain follows the targets to update, not
//! the whole tree: a substep with a few hundred particles active in one clump splits them among
//! the threads as an all-active step splits the tree. No list outlives its target (a list of all
//! pairs would be the largest array of a step), and every sum runs in walk order, whatever the
//! thread count.
//!
//! With R = z_A − z_B and g = 1/|R|, D_n = ∇ⁿg. The acceleration in A at d = x − z_A,
//! a = F0 + F1 d + ½ F2 dd + ⅙ F3 ddd, has F0 = M_B D1 + ½ D3:Q_B − ⅙ D4:O_B,
//! F1 = M_B D2 + ½ D4:Q_B, F2 = M_B D3, F3 = M_B D4; the potential follows by integration with
//! P0 = −M_B g − ½ Q_B:D2 + ⅙ O_B:D3. The D4:O terms cancel between A and B, and the rest is odd
//! in R, which is what makes the pair force antisymmetric.

use super::moments::{self, Moments};
use super::poly::{INV_FACT, Local};
use super::softening;
use super::walk::{Table, Visit};
use crate::lanes::{F4, LANES};
use crate::parallel::DisjointSlice;
use crate::particles::{Particles, V3};
use crate::tree::active::{wants, wants_node};
use crate::tree::{ActiveSet, Tree};
use rayon::prelude::*;

/// What four sources contribute (one per lane), reduced to scalars and vectors: the D_n are
/// sums of products of R and δ, so every contraction of a moment with them is built from these
/// few numbers.
struct Pair {
    r: [F4; 3],
    /// R_i R_j.
    rr: [[F4; 3]; 3],
    g: F4,
    g3: F4,
    g5: F4,
    g7: F4,
    g9: F4,
    m: F4,
    /// 3 M g⁵, −15 M g⁷, 105 M g⁹: the monopole's factors in D2…D4.
    m5: F4,
    m7: F4,
    m9: F4,
    q: [[F4; 3]; 3],
    trq: F4,
    qr: [F4; 3],
    t: [F4; 3],
    orr: [F4; 3],
    rqr: F4,
    orrr: F4,
    rt: F4,
}

impl Pair {
    #[inline(always)]
    fn new(za: &[f64; 3], b: [&Moments; LANES]) -> Pair {
        let r: [F4; 3] = std::array::from_fn(|i| F4::from_fn(|l| za[i] - b[l].z[i]));
        let mut rr = [[F4::default(); 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                rr[i][j] = r[i] * r[j];
            }
        }
        let r2 = rr[0][0] + rr[1][1] + rr[2][2];
        let g = 1.0 / r2.sqrt();
        let g2 = g * g;
        let g3 = g * g2;
        let (g5, g7, g9) = (g3 * g2, g3 * g2 * g2, g3 * g2 * g2 * g2);
        let m = F4::from_fn(|l| b[l].m);
        let q: [[F4; 3]; 3] =
            std::array::from_fn(|i| std::array::from_fn(|j| F4::from_fn(|l| b[l].q[i][j])));
        let mut qr = [F4::default(); 3];
        let mut t = [F4::default(); 3]; // t_i = O_ikk
        let mut orr = [F4::default(); 3]; // (O:RR)_i
        for i in 0..3 {
            for j in 0..3 {
                qr[i] += q[i][j] * r[j];
                t[i] += F4::from_fn(|l| b[l].o[i][j]);
            }
            // O and RR are symmetric: six distinct products
            // (o[i][s]: the pair (j, k) = moments::JK[s])
            let o = |s: usize| F4::from_fn(|l| b[l].o[i][s]);
            orr[i] = o(0) * rr[0][0]
                + o(1) * rr[1][1]
                + o(2) * rr[2][2]
                + 2.0 * (o(3) * rr[0][1] + o(4) * rr[0][2] + o(5) * rr[1][2]);
        }
        let dot = |u: &[F4; 3]| r[0] * u[0] + r[1] * u[1] + r[2] * u[2];
        Pair {
            r,
            rr,
            g,
            g3,
            g5,
            g7,
            g9,
            m,
            m5: 3.0 * m * g5,
            m7: -15.0 * m * g7,
            m9: 105.0 * m * g9,
            q,
            trq: q[0][0] + q[1][1] + q[2][2],
            qr,
            t,
            orr,
            rqr: dot(&qr),
            orrr: dot(&orr),
            rt: dot(&t),
        }
    }
    /// Φ_0 = −M g − ½ Q:D2 + ⅙ O:D3.
    #[inline(always)]
    fn p0(&self) -> F4 {
        let qd2 = 3.0 * self.g5 * self.rqr - self.g3 * self.trq;
        let od3 = -15.0 * self.g7 * self.orrr + 9.0 * self.g5 * self.rt;
        -self.m * self.g - 0.5 * qd2 + od3 / 6.0
    }
    /// F0_i = M D1 + ½ Q:D3 − ⅙ O:D4.
    #[inline(always)]
    fn f0(&self, i: usize) -> F4 {
        let (r, g3, g5, g7, g9) = (&self.r, self.g3, self.g5, self.g7, self.g9);
        let qd3 = -15.0 * g7 * r[i] * self.rqr + 3.0 * g5 * (r[i] * self.trq + 2.0 * self.qr[i]);
        let od4 = 105.0 * g9 * r[i] * self.orrr - 45.0 * g7 * (r[i] * self.rt + self.orr[i])
            + 9.0 * g5 * self.t[i];
        -self.m * r[i] * g3 + 0.5 * qd3 - od4 / 6.0
    }
    /// F1_ij = M D2 + ½ Q:D4.
    #[inline(always)]
    fn f1(&self, i: usize, j: usize) -> F4 {
        let (r, g3, g5, g7, g9) = (&self.r, self.g3, self.g5, self.g7, self.g9);
        let rij = self.rr[i][j];
        let mut qd4 = 105.0 * g9 * rij * self.rqr
            - 15.0 * g7 * (rij * self.trq + 2.0 * r[i] * self.qr[j] + 2.0 * r[j] * self.qr[i])
            + 6.0 * g5 * self.q[i][j];
        let mut md2 = self.m5 * rij;
        // the δ_ij terms, as branches on constant indices (a product with δ = 0 would not
        // fold: 0 × x is not 0 in IEEE arithmetic)
        if i == j {
            qd4 += -15.0 * g7 * self.rqr + 3.0 * g5 * self.trq;
            md2 -= self.m * g3;
        }
        md2 + 0.5 * qd4
    }
    /// F2_ijk = M D3.
    #[inline(always)]
    fn f2(&self, i: usize, j: usize, k: usize) -> F4 {
        let r = &self.r;
        let mut s = F4::default();
        if j == k {
            s += r[i];
        }
        if i == k {
            s += r[j];
        }
        if i == j {
            s += r[k];
        }
        self.m7 * self.rr[i][j] * r[k] + self.m5 * s
    }
    /// F3_ijkl = M D4.
    #[inline(always)]
    fn f3(&self, i: usize, j: usize, k: usize, l: usize) -> F4 {
        let rr = &self.rr;
        let mut s = F4::default();
        for (a, b, c, d) in [
            (i, j, k, l),
            (i, k, j, l),
            (i, l, j, k),
            (j, k, i, l),
            (j, l, i, k),
            (k, l, i, j),
        ] {
            if c == d {
                s += rr[a][b];
            }
        }
        let dd =
            ((i == j && k == l) as u8 + (i == k && j == l) as u8 + (i == l && j == k) as u8) as f64;
        self.m9 * rr[i][j] * rr[k][l] + self.m7 * s + self.m5 * dd
    }
}

/// Add the fields of four source nodes `b` (one per lane; a lane of zero moments adds
/// nothing) at target centre `za` to the local expansion `l`: the expansion of the potential of
/// each B to total order 4 in the offsets from both centres (source monopole, quadrupole and
/// octupole), written as the polynomial coefficients of poly.rs. The acceleration tensors F_n
/// enter the polynomial as −F_α / α!. Every monomial is written out with its tensor indices
/// (poly::AXES, checked by a test) so that all δ's fold at compile time.
fn add_sources(l: &mut Local, za: &[f64; 3], b: [&Moments; LANES]) {
    let p = Pair::new(za, b);
    l.c[0] += p.p0().sum();
    macro_rules! term {
        ($($k:literal => $f:ident($($ax:literal),+)),+ $(,)?) => {
            $( l.c[$k] -= (p.$f($($ax),+) * INV_FACT[$k]).sum(); )+
        };
    }
    term!(
        1 => f0(0),
        2 => f0(1),
        3 => f0(2),
        4 => f1(0, 0),
        5 => f1(0, 1),
        6 => f1(0, 2),
        7 => f1(1, 1),
        8 => f1(1, 2),
        9 => f1(2, 2),
        10 => f2(0, 0, 0),
        11 => f2(0, 0, 1),
        12 => f2(0, 0, 2),
        13 => f2(0, 1, 1),
        14 => f2(0, 1, 2),
        15 => f2(0, 2, 2),
        16 => f2(1, 1, 1),
        17 => f2(1, 1, 2),
        18 => f2(1, 2, 2),
        19 => f2(2, 2, 2),
        20 => f3(0, 0, 0, 0),
        21 => f3(0, 0, 0, 1),
        22 => f3(0, 0, 0, 2),
        23 => f3(0, 0, 1, 1),
        24 => f3(0, 0, 1, 2),
        25 => f3(0, 0, 2, 2),
        26 => f3(0, 1, 1, 1),
        27 => f3(0, 1, 1, 2),
        28 => f3(0, 1, 2, 2),
        29 => f3(0, 2, 2, 2),
        30 => f3(1, 1, 1, 1),
        31 => f3(1, 1, 1, 2),
        32 => f3(1, 1, 2, 2),
        33 => f3(1, 2, 2, 2),
        34 => f3(2, 2, 2, 2),
    );
}

/// Add the far sources of `far`, all of one target, to its expansion `l`, four at a time in
/// the list's order (the last four padded with empty sources at the first one's centre).
fn add_far(l: &mut Local, za: &[f64; 3], far: &[u32], mom: &[Moments]) {
    for ch in far.chunks(LANES) {
        let pad = Moments {
            z: mom[ch[0] as usize].z,
            ..Default::default()
        };
        let b = std::array::from_fn(|k| ch.get(k).map_or(&pad, |&s| &mom[s as usize]));
        add_sources(l, za, b);
    }
}

/// Targets of at most this share of the particles start their expansion from their parent's
/// (see [`Walker::node`]).
const TASKS: usize = 256;

/// Subtrees of at most this many particles are walked on one thread.
const SERIAL: u32 = 4 * crate::tree::LEAF_SIZE as u32;

/// What one target node's walk reuses from the last one on its thread: the pending sources,
/// its far and near sources, the near field's partners, and spare lists for the sources
/// handed to children (taken while a target's children are walked, then given back).
#[derive(Default)]
struct NodeScratch {
    stack: Vec<u32>,
    far: Vec<u32>,
    near: Vec<u32>,
    buf: NearBuf,
    spare: Vec<Vec<u32>>,
}

thread_local! {
    static NODE_SCRATCH: std::cell::Cell<NodeScratch> =
        std::cell::Cell::new(NodeScratch::default());
}

/// The walk over target nodes, top down. Each target takes the sources handed to it by its
/// parent in the walk's order (the order a single depth-first walk over ordered pairs would
/// meet them), opens sources until each is far, near or must be met by the target's children,
/// and hands those to the children, in order; a target's far sources go into its expansion,
/// its parent's expansion is shifted into it, and then its children are walked (in parallel
/// above [`SERIAL`] particles) or, at a leaf, its particles evaluated. Every sum thus runs in
/// the same order whatever the thread count, and each target's writes are its own.
struct Walker<'a> {
    p: &'a Particles,
    tree: &'a Tree,
    mom: &'a [Moments],
    walk: &'a Table,
    theta2: f64,
    g: f64,
    add: bool,
    active: Option<&'a ActiveSet>,
    /// Per node, its particles in the whole tree (empty: the tree's own counts).
    count: &'a [u32],
    /// Targets of at most `small` particles start their expansion from their parent's.
    small: u32,
    wide: bool,
    coef: DisjointSlice<'a, Local>,
    acc: DisjointSlice<'a, V3>,
    pot: DisjointSlice<'a, f64>,
}

impl Walker<'_> {
    /// A node's particles in the whole tree.
    #[inline]
    fn size(&self, k: u32) -> u32 {
        let k = k as usize;
        self.count
            .get(k)
            .copied()
            .unwrap_or(self.tree.nodes[k].count)
    }

    /// Target `t` (with a particle to update), its parent `up`, the sources handed to it.
    fn node(&self, t: u32, up: Option<u32>, handed: &[u32]) {
        let walk = self.walk;
        let mut sc = NODE_SCRATCH.take();
        let NodeScratch {
            stack,
            far,
            near,
            buf,
            spare,
        } = &mut sc;
        let (c1, c2) = (t + 1, self.tree.nodes[t as usize].right);
        let leaf = c2 == 0;
        let mut list = || {
            let mut v = spare.pop().unwrap_or_default();
            v.clear();
            v
        };
        let (mut to1, mut to2) = if leaf {
            (Vec::new(), Vec::new())
        } else {
            (list(), list())
        };
        stack.clear();
        stack.extend(handed.iter().rev());
        far.clear();
        near.clear();
        while let Some(b) = stack.pop() {
            match walk.decide(self.theta2, t, b) {
                Visit::Skip => {}
                Visit::Far => far.push(b),
                Visit::Near => near.push(b),
                Visit::SplitB => {
                    // (as walk::open_by: the first child taken first)
                    stack.push(walk.right(b));
                    stack.push(b + 1);
                }
                Visit::SplitA => {
                    to1.push(b);
                    to2.push(b);
                }
                Visit::SplitSelf => {
                    // (the order walk::open_by takes the four pairs in)
                    to1.extend([c1, c2]);
                    to2.extend([c2, c1]);
                }
            }
        }
        let z = self.mom[t as usize].z;
        // SAFETY: node t is written by this call alone, its parent no longer written
        let c = unsafe { self.coef.get_mut(t as usize) };
        // the parent's expansion, shifted here (Dehnen 2002 §2.3, L2L): before the own far
        // sources at a target the size of a walk task (≤ n/TASKS particles) whose parent is
        // larger, after them elsewhere (the order the walk of top and tasks summed them in,
        // so that the bits are those of that walk)
        let shift = |c: &mut Local| {
            if let Some(q) = up {
                let zq = self.mom[q as usize].z;
                // SAFETY: the parent's expansion is complete and no longer written
                let parent = unsafe { self.coef.get(q as usize) };
                c.add(&parent.shifted(&[z[0] - zq[0], z[1] - zq[1], z[2] - zq[2]]));
            }
        };
        let first = up.is_some_and(|q| self.size(t) <= self.small && self.size(q) > self.small);
        if first {
            shift(c);
        }
        if !far.is_empty() {
            add_far(c, &z, far, self.mom);
        }
        if !first {
            shift(c);
        }
        if leaf {
            self.leaf(t, near, buf);
            NODE_SCRATCH.set(sc);
            return;
        }
        NODE_SCRATCH.set(sc);
        let want = |k: u32| wants_node(self.active, k as usize);
        let (w1, w2) = (want(c1), want(c2));
        if w1 && w2 && self.tree.nodes[t as usize].count > SERIAL {
            rayon::join(
                || self.node(c1, Some(t), &to1),
                || self.node(c2, Some(t), &to2),
            );
        } else {
            if w1 {
                self.node(c1, Some(t), &to1);
            }
            if w2 {
                self.node(c2, Some(t), &to2);
            }
        }
        let mut sc = NODE_SCRATCH.take();
        sc.spare.extend([to1, to2]);
        NODE_SCRATCH.set(sc);
    }

    /// Leaf k's particles to update: the far field from its expansion, the near field summed
    /// over the particles of its near sources (`near`, in the walk's order).
    fn leaf(&self, k: u32, near: &[u32], buf: &mut NearBuf) {
        let (p, tree) = (self.p, self.tree);
        // the near-field partners as flat arrays (accreted particles get m = 0), so the pair
        // loop below has no branches and vectorises
        buf.clear();
        for &b in near {
            let nb = &tree.nodes[b as usize];
            buf.extend(p, nb.start as usize..(nb.start + nb.count) as usize);
        }
        let nd = &tree.nodes[k as usize];
        // SAFETY: leaf k's expansion is complete
        let cf = unsafe { self.coef.get(k as usize) };
        let z = self.mom[k as usize].z;
        let g = self.g;
        for a in nd.start as usize..(nd.start + nd.count) as usize {
            let ha = p.h[a];
            if ha <= 0.0 || !wants(self.active, a) {
                continue;
            }
            let xa = p.pos[a];
            let d = [xa[0] - z[0], xa[1] - z[1], xa[2] - z[2]];
            let (far, far_phi) = cf.eval(&d);
            let (near, near_phi) = if self.wide {
                // SAFETY: the processor has AVX-512F (checked by avx512())
                #[cfg(target_arch = "x86_64")]
                unsafe {
                    buf.sum_avx512(&xa, softening::COINCIDENT * ha)
                }
                #[cfg(not(target_arch = "x86_64"))]
                buf.sum(&xa, softening::COINCIDENT * ha)
            } else {
                buf.sum(&xa, softening::COINCIDENT * ha)
            };
            let phi = far_phi + near_phi + p.mass(a) * softening::potential(0.0, ha);
            let ga = V3::new(
                g * (far[0] + near[0]),
                g * (far[1] + near[1]),
                g * (far[2] + near[2]),
            );
            // SAFETY: particle a belongs to leaf k, walked once
            unsafe {
                if !self.add {
                    self.acc.set(a, ga);
                } else if p.is_live_gas(a) {
                    self.acc.set(a, *self.acc.get(a) + ga);
                }
                self.pot.set(a, g * phi);
            }
        }
    }
}

/// The storage an evaluation reuses from the last one on its thread: the expansions (1.1 MB at
/// 32 799 particles, whose allocation and clearing cost 0.09 ms, a twentieth of a sparse
/// substep's gravity) and the walk's table. Taken for the evaluation and put back after it (an
/// evaluation that finds it taken, nested in another's wait on the same thread, starts afresh).
#[derive(Default)]
struct Scratch {
    coef: Vec<Local>,
    walk: Table,
}

thread_local! {
    static SCRATCH: std::cell::Cell<Scratch> = std::cell::Cell::new(Scratch::default());
}

/// Unsoftened (1/r²) gravitational acceleration and potential Φ (per unit mass) of every
/// particle, plus the self term m_a φ(0, h_a) of the potential, with opening parameter θ
/// (`tree_accuracy`). Kernel softening enters as a correction over neighbour pairs
/// (`softening::pair_correction`), added by the hydro force loop in a run and by
/// [`softened`] standalone. The tree must be built and refitted over `p`.
pub fn gravity(
    p: &Particles,
    tree: &Tree,
    theta: f64,
    g: f64,
    acc: &mut Vec<V3>,
    pot: &mut Vec<f64>,
) {
    acc.clear();
    acc.resize(p.len(), V3::zeros());
    evaluate(p, tree, theta, g, acc, pot, false, None, None, None);
}

/// [`gravity`] with the accelerations added to those in `acc` (the hydro ones, in a run) of
/// the particles that move (`Particles::is_live_gas`), so that no separate gravity array is
/// held.
pub fn gravity_add(
    p: &Particles,
    tree: &Tree,
    theta: f64,
    g: f64,
    acc: &mut [V3],
    pot: &mut Vec<f64>,
) {
    assert_eq!(acc.len(), p.len());
    evaluate(p, tree, theta, g, acc, pot, true, None, None, None);
}

/// The particles to compute for and the node moments to start from: `active`'s particles
/// alone (the walk visits no target subtree without one; the others' entries are left as they
/// are), from `mom` built over the tree at the present positions ([`moments::build`]).
pub struct Only<'a> {
    pub active: &'a ActiveSet,
    pub mom: &'a [Moments],
}

/// The particle counts of the whole tree, where the tree walked holds only part of it (the
/// locally essential tree of a distributed run, src/domains/gravity.rs): per node of the tree
/// walked, its count in the whole tree, and the whole tree's particles. Where a node's
/// expansion starts (from its parent's, or from its own far pairs: see the walk) is chosen
/// from them, as on one rank: it sets the order of the node's sums, and so their bits.
pub struct Whole<'a> {
    pub n: usize,
    pub count: &'a [u32],
}

/// [`gravity`] for `only`'s active particles: their accelerations (to `acc`, which holds one
/// entry per particle) and potentials. With `whole`, `tree` is part of a whole one: the field
/// is the whole tree's, provided the part holds every node and leaf the walk for those
/// particles visits (what src/domains/gravity.rs makes sure of).
#[allow(clippy::too_many_arguments)]
pub fn gravity_of(
    p: &Particles,
    tree: &Tree,
    theta: f64,
    g: f64,
    acc: &mut [V3],
    pot: &mut Vec<f64>,
    only: Only<'_>,
    whole: Option<Whole<'_>>,
) {
    assert_eq!(acc.len(), p.len());
    assert_eq!(only.mom.len(), tree.nodes.len());
    if let Some(w) = &whole {
        assert_eq!(w.count.len(), tree.nodes.len());
    }
    evaluate(
        p,
        tree,
        theta,
        g,
        acc,
        pot,
        false,
        Some(only.active),
        Some(only.mom),
        whole,
    );
}

#[allow(clippy::too_many_arguments)]
fn evaluate(
    p: &Particles,
    tree: &Tree,
    theta: f64,
    g: f64,
    acc: &mut [V3],
    pot: &mut Vec<f64>,
    add: bool,
    active: Option<&ActiveSet>,
    built: Option<&[Moments]>,
    whole: Option<Whole<'_>>,
) {
    let n = p.len();
    if active.is_none() {
        pot.clear();
    }
    pot.resize(n, 0.0);
    let nn = tree.nodes.len();
    if nn == 0 || !wants_node(active, 0) {
        return;
    }
    let own;
    let mom: &[Moments] = match built {
        Some(m) => m,
        None => {
            own = moments::build(tree, p);
            &own
        }
    };
    let Scratch { mut coef, mut walk } = SCRATCH.take();
    walk.fill(tree, mom);
    // cleared where read: at the nodes with a particle to update
    match active {
        None => {
            coef.clear();
            coef.resize(nn, Local::default());
        }
        Some(set) => {
            coef.resize(nn, Local::default());
            for (c, _) in coef.iter_mut().zip(&set.node).filter(|(_, w)| **w) {
                *c = Local::default();
            }
        }
    }
    // (a node's particles in the whole tree: where its expansion starts from its parent's
    // sets the order of its sums, and so their bits, chosen as on one rank)
    let (n_whole, count) = match &whole {
        Some(w) => (w.n, w.count),
        None => (n, &[][..]),
    };
    let w = Walker {
        p,
        tree,
        mom,
        walk: &walk,
        theta2: theta * theta,
        g,
        add,
        active,
        count,
        small: (n_whole / TASKS).max(crate::tree::LEAF_SIZE) as u32,
        wide: avx512(),
        coef: DisjointSlice::new(&mut coef),
        acc: DisjointSlice::new(acc),
        pot: DisjointSlice::new(pot),
    };
    // the root with itself
    w.node(0, None, &[0]);
    SCRATCH.set(Scratch { coef, walk });
}

/// Near-field partners of one leaf, structure-of-arrays.
#[derive(Default)]
struct NearBuf {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    m: Vec<f64>,
    /// softening::COINCIDENT × h of the partner.
    e: Vec<f64>,
}

impl NearBuf {
    fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.m.clear();
        self.e.clear();
    }
    /// Append the particles of `range` (a source node's, contiguous in tree order), accreted
    /// ones with m = 0: the arrays grown once, then filled in one pass without a branch.
    fn extend(&mut self, p: &Particles, range: std::ops::Range<usize>) {
        let (s, e) = (self.m.len(), self.m.len() + range.len());
        for v in [
            &mut self.x,
            &mut self.y,
            &mut self.z,
            &mut self.m,
            &mut self.e,
        ] {
            v.resize(e, 0.0);
        }
        let (pos, h, it) = (&p.pos[range.clone()], &p.h[range.clone()], &p.itype[range]);
        for (((x, y), (z, m)), (e, ((pb, &hb), &ib))) in self.x[s..]
            .iter_mut()
            .zip(self.y[s..].iter_mut())
            .zip(self.z[s..].iter_mut().zip(self.m[s..].iter_mut()))
            .zip(self.e[s..].iter_mut().zip(pos.iter().zip(h).zip(it)))
        {
            (*x, *y, *z) = (pb[0], pb[1], pb[2]);
            let mb = p.massoftype[(ib.max(1) - 1) as usize];
            *m = if hb > 0.0 { mb } else { 0.0 };
            *e = softening::COINCIDENT * hb;
        }
    }
    #[cfg(test)]
    fn push(&mut self, x: V3, m: f64, h: f64) {
        self.x.push(x[0]);
        self.y.push(x[1]);
        self.z.push(x[2]);
        self.m.push(m);
        self.e.push(softening::COINCIDENT * h);
    }
    /// Plain 1/r² acceleration and −1/r potential at `xa` from every partner; the particle
    /// itself and any partner closer than COINCIDENT × min(h_a, h_b) (`ea` = COINCIDENT × h_a)
    /// contribute nothing — their whole softened pair term comes from the correction
    /// (softening::coincident).
    ///
    /// The sum runs in `SUMS` independent partial sums (partner b goes to sum b mod SUMS),
    /// added in a fixed order at the end: the compiler may not reorder one floating-point sum,
    /// but it vectorises independent lanes, and the result stays the same for any thread count.
    #[inline]
    fn sum(&self, xa: &V3, ea: f64) -> ([f64; 3], f64) {
        const SUMS: usize = 8;
        let n = self.m.len();
        let full = n - n % SUMS;
        let (mut ax, mut ay, mut az, mut ph) = ([0.0; SUMS], [0.0; SUMS], [0.0; SUMS], [0.0; SUMS]);
        let mut one = |l: usize, bx: f64, by: f64, bz: f64, m: f64, eb: f64| {
            let dx = xa[0] - bx;
            let dy = xa[1] - by;
            let dz = xa[2] - bz;
            let r2 = dx * dx + dy * dy + dz * dz;
            let t = ea.min(eb);
            let rinv = if r2 > t * t && r2 > 0.0 {
                1.0 / r2.sqrt()
            } else {
                0.0
            };
            let mr = m * rinv;
            let f = mr * rinv * rinv;
            ax[l] -= f * dx;
            ay[l] -= f * dy;
            az[l] -= f * dz;
            ph[l] -= mr;
        };
        for (((x, y), (z, m)), e) in self.x[..full]
            .chunks_exact(SUMS)
            .zip(self.y[..full].chunks_exact(SUMS))
            .zip(
                self.z[..full]
                    .chunks_exact(SUMS)
                    .zip(self.m[..full].chunks_exact(SUMS)),
            )
            .zip(self.e[..full].chunks_exact(SUMS))
        {
            for l in 0..SUMS {
                one(l, x[l], y[l], z[l], m[l], e[l]);
            }
        }
        for b in full..n {
            one(
                b - full,
                self.x[b],
                self.y[b],
                self.z[b],
                self.m[b],
                self.e[b],
            );
        }
        let total = |v: [f64; SUMS]| v.iter().sum::<f64>();
        ([total(ax), total(ay), total(az)], total(ph))
    }
}

/// Whether the near-field sums can use AVX-512 (decided once per evaluation).
fn avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(target_arch = "x86_64")]
impl NearBuf {
    /// [`NearBuf::sum`] eight partners at a time with AVX-512, where 1/r comes from the
    /// hardware's 14-bit reciprocal square root and two Newton steps y ← y (3 − r² y²)/2
    /// (relative error 2⁻¹⁴ → 3e-9 → ~1e-16), instead of a √ and a ÷ that keep the divider
    /// busy for most of the pair's cost. A pair's 1/r depends only on r², which is the same
    /// seen from either particle, so the pair forces stay exactly antisymmetric; and the lanes
    /// and their final sum are in a fixed order, so the result is the same for any thread
    /// count. Pairs with r² below the smallest normal number (coincident particles) contribute
    /// nothing, as in the plain sum.
    ///
    /// # Safety
    /// The processor must support AVX-512F.
    #[target_feature(enable = "avx512f")]
    unsafe fn sum_avx512(&self, xa: &V3, ea: f64) -> ([f64; 3], f64) {
        use std::arch::x86_64::*;
        let n = self.m.len();
        let (px, py, pz, pm, pe) = (
            self.x.as_ptr(),
            self.y.as_ptr(),
            self.z.as_ptr(),
            self.m.as_ptr(),
            self.e.as_ptr(),
        );
        let eav = _mm512_set1_pd(ea);
        let (xa0, xa1, xa2) = (
            _mm512_set1_pd(xa[0]),
            _mm512_set1_pd(xa[1]),
            _mm512_set1_pd(xa[2]),
        );
        let (half, three_half, tiny) = (
            _mm512_set1_pd(0.5),
            _mm512_set1_pd(1.5),
            _mm512_set1_pd(f64::MIN_POSITIVE),
        );
        let mut ax = _mm512_setzero_pd();
        let mut ay = _mm512_setzero_pd();
        let mut az = _mm512_setzero_pd();
        let mut ph = _mm512_setzero_pd();
        let mut k = 0;
        while k < n {
            // the last chunk loads only what is there (masked lanes read 0: m = 0 adds nothing)
            let mask: __mmask8 = if n - k >= 8 {
                0xff
            } else {
                (1u8 << (n - k)) - 1
            };
            // SAFETY: masked loads touch only indices k .. min(k + 8, n)
            let (bx, by, bz, bm) = unsafe {
                (
                    _mm512_maskz_loadu_pd(mask, px.add(k)),
                    _mm512_maskz_loadu_pd(mask, py.add(k)),
                    _mm512_maskz_loadu_pd(mask, pz.add(k)),
                    _mm512_maskz_loadu_pd(mask, pm.add(k)),
                )
            };
            let dx = _mm512_sub_pd(xa0, bx);
            let dy = _mm512_sub_pd(xa1, by);
            let dz = _mm512_sub_pd(xa2, bz);
            let r2 = _mm512_add_pd(
                _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
                _mm512_mul_pd(dz, dz),
            );
            let mut y = _mm512_rsqrt14_pd(r2);
            for _ in 0..2 {
                let t = _mm512_mul_pd(_mm512_mul_pd(r2, y), y);
                y = _mm512_mul_pd(y, _mm512_fnmadd_pd(half, t, three_half));
            }
            // SAFETY: as the loads above
            let be = unsafe { _mm512_maskz_loadu_pd(mask, pe.add(k)) };
            let t = _mm512_min_pd(eav, be);
            let live = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(mask, r2, tiny)
                & _mm512_mask_cmp_pd_mask::<_CMP_GT_OQ>(mask, r2, _mm512_mul_pd(t, t));
            let rinv = _mm512_maskz_mov_pd(live, y);
            let mr = _mm512_mul_pd(bm, rinv);
            let f = _mm512_mul_pd(_mm512_mul_pd(mr, rinv), rinv);
            ax = _mm512_fnmadd_pd(f, dx, ax);
            ay = _mm512_fnmadd_pd(f, dy, ay);
            az = _mm512_fnmadd_pd(f, dz, az);
            ph = _mm512_sub_pd(ph, mr);
            k += 8;
        }
        (
            [
                _mm512_reduce_add_pd(ax),
                _mm512_reduce_add_pd(ay),
                _mm512_reduce_add_pd(az),
            ],
            _mm512_reduce_add_pd(ph),
        )
    }
}

/// Softened gravity standalone (tests, benches, tools): the FMM plus the softening correction
/// over neighbour pairs found with the tree.
pub fn softened(
    p: &Particles,
    tree: &Tree,
    theta: f64,
    g: f64,
    acc: &mut Vec<V3>,
    pot: &mut Vec<f64>,
) {
    gravity(p, tree, theta, g, acc, pot);
    let dom = crate::boundary::Domain::open();
    let corr: Vec<(V3, f64)> = (0..p.len())
        .into_par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(stack, cand), a| {
                if p.h[a] <= 0.0 {
                    return (V3::zeros(), 0.0);
                }
                let c = [p.pos[a][0], p.pos[a][1], p.pos[a][2]];
                crate::tree::candidates(tree, &dom, &c, &[0.0; 3], 2.0 * p.h[a], 2.0, stack, cand);
                let mut da = V3::zeros();
                let mut dp = 0.0;
                for &b in cand.iter() {
                    let b = b as usize;
                    if b == a || p.h[b] <= 0.0 {
                        continue;
                    }
                    let d = p.pos[a] - p.pos[b];
                    let r = d.norm();
                    if r == 0.0 {
                        dp += p.mass(b) * softening::potential(0.0, p.h[a]);
                        continue;
                    }
                    if r >= 2.0 * p.h[a] && r >= 2.0 * p.h[b] {
                        continue;
                    }
                    let (df, dph) = softening::pair_correction(r, p.h[a], p.h[b]);
                    da -= d * (p.mass(b) * df / r);
                    dp += p.mass(b) * dph;
                }
                (da * g, dp * g)
            },
        )
        .collect();
    for (i, (da, dp)) in corr.into_iter().enumerate() {
        acc[i] += da;
        pot[i] += dp;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gravity::poly::{AXES, NMONO};

    /// The walk for a few active particles gives each of them the field of the all-active walk,
    /// bit for bit, on any thread count, and leaves the others' entries alone: a target's
    /// sources depend on the tree alone, not on which other targets are walked.
    #[test]
    fn sparse_walk_gives_the_all_active_field() {
        use crate::rng::XorShift;
        let mut rng = XorShift(11);
        let n = 5000;
        let mut p = Particles::default();
        for _ in 0..n {
            // a centrally condensed cloud: the walk's targets at all depths
            let r = rng.next_f64().powi(2);
            let x = V3::new(
                rng.next_f64() - 0.5,
                rng.next_f64() - 0.5,
                rng.next_f64() - 0.5,
            );
            p.push(x * r, Default::default(), 0.02, 1);
        }
        p.massoftype[0] = 1.0 / n as f64;
        let (mut tree, order) = Tree::build(&p.pos);
        p.permute(&order);
        tree.refit(&p.pos, &p.h);
        let (mut acc, mut pot) = (Vec::new(), Vec::new());
        gravity(&p, &tree, 0.5, 1.0, &mut acc, &mut pot);
        let mom = moments::build(&tree, &p);
        for every in [7, 97, 1301] {
            let mut set = ActiveSet {
                mask: (0..n).map(|i| i % every == 3).collect(),
                ..Default::default()
            };
            set.mark_nodes(&tree);
            for threads in [1, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let (mut a, mut ph) = (vec![V3::new(9.0, 9.0, 9.0); n], vec![9.0; n]);
                let only = Only {
                    active: &set,
                    mom: &mom,
                };
                pool.install(|| gravity_of(&p, &tree, 0.5, 1.0, &mut a, &mut ph, only, None));
                for i in 0..n {
                    if set.mask[i] {
                        assert_eq!(
                            a[i], acc[i],
                            "particle {i}, every {every}, {threads} threads"
                        );
                        assert_eq!(ph[i], pot[i], "particle {i}, every {every}");
                    } else {
                        assert_eq!((a[i], ph[i]), (V3::new(9.0, 9.0, 9.0), 9.0));
                    }
                }
            }
        }
    }

    /// The written-out monomials of add_sources follow poly's ordering: each coefficient equals
    /// the one built from the table of tensor indices.
    #[test]
    fn written_out_terms_match_the_table() {
        let mut b = Moments {
            m: 1.3,
            z: [0.1, -0.2, 0.05],
            ..Default::default()
        };
        for i in 0..3 {
            for j in 0..3 {
                b.q[i][j] = 0.01 * ((i + 1) * (j + 1)) as f64;
            }
            for (s, &(j, k)) in moments::JK.iter().enumerate() {
                b.o[i][s] = 1e-3 * ((i + 2) * (j + 1) * (k + 3)) as f64;
            }
        }
        let za = [2.0, 1.1, -0.7];
        let mut l = Local::default();
        add_far(&mut l, &za, &[0], &[b]);
        let pad = Moments {
            z: b.z,
            ..Default::default()
        };
        let p = Pair::new(&za, [&b, &pad, &pad, &pad]);
        for k in 1..NMONO {
            let a = AXES[k];
            let deg = crate::gravity::poly::EXPS[k].iter().sum::<u8>();
            let f = match deg {
                1 => p.f0(a[0]),
                2 => p.f1(a[0], a[1]),
                3 => p.f2(a[0], a[1], a[2]),
                _ => p.f3(a[0], a[1], a[2], a[3]),
            };
            // the padding lanes add nothing
            assert_eq!(l.c[k], -f.to_array()[0] * INV_FACT[k], "monomial {k}");
        }
        // four sources at once (and a fifth in a padded second chunk) agree with one at a time
        let mom: Vec<Moments> = (0..5)
            .map(|s| {
                let mut m = b;
                m.m *= 1.0 + 0.3 * s as f64;
                m.z[s % 3] += 0.2 * s as f64;
                m.q[0][1] *= -(s as f64);
                m.o[2][3] += 1e-3 * s as f64;
                m
            })
            .collect();
        let sources: Vec<u32> = (0..5).collect();
        let mut all = Local::default();
        add_far(&mut all, &za, &sources, &mom);
        let mut each = Local::default();
        for s in &sources {
            add_far(&mut each, &za, std::slice::from_ref(s), &mom);
        }
        for k in 0..NMONO {
            let tol = 1e-14 * each.c[k].abs().max(1e-300);
            assert!(
                (all.c[k] - each.c[k]).abs() <= tol,
                "monomial {k}: {} {}",
                all.c[k],
                each.c[k]
            );
        }
    }

    /// The AVX-512 near-field sum (reciprocal square root and Newton steps) agrees with the
    /// plain one to round-off, including a coincident partner and a ragged last chunk.
    #[test]
    fn wide_near_sum_matches_plain() {
        if !avx512() {
            eprintln!("no AVX-512 here: nothing to compare");
            return;
        }
        let mut buf = NearBuf::default();
        let xa = V3::new(0.3, -0.1, 0.2);
        buf.push(xa, 0.7, 0.1);
        // a partner within COINCIDENT h of xa: left out by both
        buf.push(xa + V3::new(1e-5, 0.0, 0.0), 0.7, 0.1);
        for k in 0..37 {
            let t = k as f64;
            buf.push(
                V3::new((t * 0.37).sin(), (t * 0.71).cos(), (t * 1.3).sin() * 0.5),
                1.0 + 0.1 * t,
                0.1,
            );
        }
        let ea = softening::COINCIDENT * 0.1;
        let (a, p) = buf.sum(&xa, ea);
        // the near-coincident partner contributes nothing: the same sum without it
        let mut without = NearBuf::default();
        for k in (0..buf.m.len()).filter(|&k| k != 1) {
            without.push(V3::new(buf.x[k], buf.y[k], buf.z[k]), buf.m[k], 0.1);
        }
        let (c, _) = without.sum(&xa, ea);
        assert!((a[0] - c[0]).abs() < 1e-12 * c[0].abs(), "{a:?} {c:?}");
        // SAFETY: checked above
        let (b, q) = unsafe { buf.sum_avx512(&xa, ea) };
        for k in 0..3 {
            assert!(
                (a[k] - b[k]).abs() < 1e-13 * a[k].abs().max(1.0),
                "{a:?} {b:?}"
            );
        }
        assert!((p - q).abs() < 1e-13 * p.abs(), "{p} {q}");
    }
}
