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
//! With R = z_A − z_B and g = 1/|R|, D_n = ∇ⁿg. The acceleration in A at d = x − z_A,
//! a = F0 + F1 d + ½ F2 dd + ⅙ F3 ddd, has F0 = M_B D1 + ½ D3:Q_B − ⅙ D4:O_B,
//! F1 = M_B D2 + ½ D4:Q_B, F2 = M_B D3, F3 = M_B D4; the potential follows by integration with
//! P0 = −M_B g − ½ Q_B:D2 + ⅙ O_B:D3. The D4:O terms cancel between A and B, and the rest is odd
//! in R, which is what makes the pair force antisymmetric.

use super::moments::{self, Moments};
use super::poly::{Local, NMONO, tables};
use super::softening;
use crate::parallel::DisjointSlice;
use crate::particles::{Particles, V3};
use crate::tree::Tree;
use rayon::prelude::*;

/// Add the field of source node `b` at target centre `za` to the local expansion `l`: the
/// expansion of the potential of B to total order 4 in the offsets from both centres (source
/// monopole, quadrupole and octupole), written as the polynomial coefficients of poly.rs.
fn add_source(l: &mut Local, za: &[f64; 3], b: &Moments) {
    let r = [za[0] - b.z[0], za[1] - b.z[1], za[2] - b.z[2]];
    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let rinv = 1.0 / r2.sqrt();
    let r3 = rinv * rinv * rinv;
    let r5 = r3 * rinv * rinv;
    let r7 = r5 * rinv * rinv;
    let r9 = r7 * rinv * rinv;
    let m = b.m;
    let q = &b.q;
    let o = &b.o;
    // contractions of the moments with R: the D_n are sums of products of R and δ, so every
    // moment contraction reduces to these few scalars and vectors
    let trq = q[0][0] + q[1][1] + q[2][2];
    let mut qr = [0.0; 3];
    let mut t = [0.0; 3]; // t_i = O_ikk
    let mut orr = [0.0; 3]; // (O:RR)_i
    for i in 0..3 {
        for j in 0..3 {
            qr[i] += q[i][j] * r[j];
            t[i] += o[i][j][j];
            for k in 0..3 {
                orr[i] += o[i][j][k] * r[j] * r[k];
            }
        }
    }
    let rqr = r[0] * qr[0] + r[1] * qr[1] + r[2] * qr[2];
    let orrr = r[0] * orr[0] + r[1] * orr[1] + r[2] * orr[2];
    let rt = r[0] * t[0] + r[1] * t[1] + r[2] * t[2];
    let del = |i: usize, j: usize| if i == j { 1.0 } else { 0.0 };
    let tb = tables();
    // Φ_0 = −M g − ½ Q:D2 + ⅙ O:D3
    let qd2 = 3.0 * r5 * rqr - r3 * trq;
    let od3 = -15.0 * r7 * orrr + 9.0 * r5 * rt;
    l.c[0] += -m * rinv - 0.5 * qd2 + od3 / 6.0;
    // the acceleration tensors F_n enter the potential polynomial as −F_α / α!; monomials are
    // ordered by degree: 1..4 linear, 4..10 quadratic, 10..20 cubic, 20..35 quartic
    for k in 1..4 {
        // F0 = M D1 + ½ Q:D3 − ⅙ O:D4
        let i = tb.axes[k][0];
        let qd3 = -15.0 * r7 * r[i] * rqr + 3.0 * r5 * (r[i] * trq + 2.0 * qr[i]);
        let od4 = 105.0 * r9 * r[i] * orrr - 45.0 * r7 * (r[i] * rt + orr[i]) + 9.0 * r5 * t[i];
        l.c[k] -= -m * r[i] * r3 + 0.5 * qd3 - od4 / 6.0;
    }
    for k in 4..10 {
        // F1 = M D2 + ½ Q:D4
        let (i, j) = (tb.axes[k][0], tb.axes[k][1]);
        let (rij, dij) = (r[i] * r[j], del(i, j));
        let qd4 = 105.0 * r9 * rij * rqr
            - 15.0 * r7 * (rij * trq + 2.0 * r[i] * qr[j] + 2.0 * r[j] * qr[i] + dij * rqr)
            + 3.0 * r5 * (dij * trq + 2.0 * q[i][j]);
        l.c[k] -= (m * (3.0 * rij * r5 - dij * r3) + 0.5 * qd4) * tb.inv_fact[k];
    }
    let (m5, m7, m9) = (m * r5, m * r7, m * r9);
    for k in 10..20 {
        let [i, j, kk, _] = tb.axes[k];
        let d3 = -15.0 * r[i] * r[j] * r[kk] * m7
            + 3.0 * (r[i] * del(j, kk) + r[j] * del(i, kk) + r[kk] * del(i, j)) * m5;
        l.c[k] -= d3 * tb.inv_fact[k];
    }
    for k in 20..NMONO {
        let [i, j, kk, ll] = tb.axes[k];
        let d4 = 105.0 * r[i] * r[j] * r[kk] * r[ll] * m9
            - 15.0
                * (r[i] * r[j] * del(kk, ll)
                    + r[i] * r[kk] * del(j, ll)
                    + r[i] * r[ll] * del(j, kk)
                    + r[j] * r[kk] * del(i, ll)
                    + r[j] * r[ll] * del(i, kk)
                    + r[kk] * r[ll] * del(i, j))
                * m7
            + 3.0
                * (del(i, j) * del(kk, ll) + del(i, kk) * del(j, ll) + del(i, ll) * del(j, kk))
                * m5;
        l.c[k] -= d4 * tb.inv_fact[k];
    }
}

/// Interaction lists of one dual walk.
struct Lists {
    far: Vec<(u32, u32)>,
    near: Vec<(u32, u32)>,
}

fn walk(tree: &Tree, mom: &[Moments], theta: f64) -> Lists {
    let mut l = Lists {
        far: Vec::new(),
        near: Vec::new(),
    };
    if tree.nodes.is_empty() {
        return l;
    }
    let mut stack: Vec<(u32, u32)> = vec![(0, 0)];
    while let Some((a, b)) = stack.pop() {
        let (na, nb) = (&tree.nodes[a as usize], &tree.nodes[b as usize]);
        let (ma, mb) = (&mom[a as usize], &mom[b as usize]);
        if ma.m == 0.0 || mb.m == 0.0 {
            continue;
        }
        if a == b {
            if na.is_leaf() {
                l.near.push((a, a));
            } else {
                let (c1, c2) = (a + 1, na.right);
                stack.push((c2, c2));
                stack.push((c1, c2));
                stack.push((c1, c1));
            }
            continue;
        }
        let d = [ma.z[0] - mb.z[0], ma.z[1] - mb.z[1], ma.z[2] - mb.z[2]];
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let sep = ma.rmax + mb.rmax;
        if sep < theta * r {
            l.far.push((a, b));
        } else if na.is_leaf() && nb.is_leaf() {
            l.near.push((a, b));
        } else {
            // open the bigger node (or the one that can be opened)
            let split_a = !na.is_leaf() && (nb.is_leaf() || ma.rmax >= mb.rmax);
            if split_a {
                stack.push((na.right, b));
                stack.push((a + 1, b));
            } else {
                stack.push((a, nb.right));
                stack.push((a, b + 1));
            }
        }
    }
    l
}

/// Compressed per-node lists: partners of node k are `idx[off[k]..off[k+1]]`.
fn csr(n: usize, pairs: &[(u32, u32)], both: bool) -> (Vec<usize>, Vec<u32>) {
    let mut cnt = vec![0usize; n + 1];
    for &(a, b) in pairs {
        cnt[a as usize + 1] += 1;
        if both && a != b {
            cnt[b as usize + 1] += 1;
        }
    }
    for k in 0..n {
        cnt[k + 1] += cnt[k];
    }
    let mut fill = cnt.clone();
    let mut idx = vec![0u32; cnt[n]];
    for &(a, b) in pairs {
        idx[fill[a as usize]] = b;
        fill[a as usize] += 1;
        if both && a != b {
            idx[fill[b as usize]] = a;
            fill[b as usize] += 1;
        }
    }
    // the walk is serial, so this order (and every sum over it) is the same for any thread count
    (cnt, idx)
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
    let n = p.len();
    acc.clear();
    acc.resize(n, V3::zeros());
    pot.clear();
    pot.resize(n, 0.0);
    let nn = tree.nodes.len();
    if nn == 0 {
        return;
    }
    let mom = moments::build(tree, p);
    let Lists { far, near } = walk(tree, &mom, theta);
    // far field: each node's own expansion from its far partners (each list is freed as soon
    // as it has been turned into per-node form, so the peak memory holds one of them)
    let (foff, fidx) = csr(nn, &far, true);
    drop(far);
    let mut coef: Vec<Local> = (0..nn)
        .into_par_iter()
        .map(|k| {
            let mut c = Local::default();
            for &b in &fidx[foff[k]..foff[k + 1]] {
                add_source(&mut c, &mom[k].z, &mom[b as usize]);
            }
            c
        })
        .collect();
    // downward pass: parents precede children in the node array
    for k in 0..nn {
        let nd = &tree.nodes[k];
        if nd.is_leaf() {
            continue;
        }
        for c in [k + 1, nd.right as usize] {
            let d = [
                mom[c].z[0] - mom[k].z[0],
                mom[c].z[1] - mom[k].z[1],
                mom[c].z[2] - mom[k].z[2],
            ];
            let s = coef[k].shifted(&d);
            coef[c].add(&s);
        }
    }
    drop((foff, fidx));
    let (noff, nidx) = csr(nn, &near, true);
    drop(near);
    let oacc = DisjointSlice::new(acc);
    let opot = DisjointSlice::new(pot);
    tree.leaves
        .par_iter()
        .for_each_init(NearBuf::default, |buf, &leaf| {
            let k = leaf as usize;
            let nd = &tree.nodes[k];
            let cf = &coef[k];
            let z = mom[k].z;
            // the near-field partners of this leaf as flat arrays (accreted particles get m = 0),
            // so the pair loop below has no branches and vectorises
            buf.clear();
            for &bl in &nidx[noff[k]..noff[k + 1]] {
                let nb = &tree.nodes[bl as usize];
                for b in nb.start as usize..(nb.start + nb.count) as usize {
                    buf.push(p.pos[b], if p.h[b] > 0.0 { p.mass(b) } else { 0.0 });
                }
            }
            for a in nd.start as usize..(nd.start + nd.count) as usize {
                let ha = p.h[a];
                if ha <= 0.0 {
                    continue;
                }
                let xa = p.pos[a];
                let d = [xa[0] - z[0], xa[1] - z[1], xa[2] - z[2]];
                let (far, far_phi) = cf.eval(&d);
                let (near, near_phi) = buf.sum(&xa);
                let phi = far_phi + near_phi + p.mass(a) * softening::potential(0.0, ha);
                // SAFETY: particle a belongs to this leaf only
                unsafe {
                    oacc.set(
                        a,
                        V3::new(
                            g * (far[0] + near[0]),
                            g * (far[1] + near[1]),
                            g * (far[2] + near[2]),
                        ),
                    );
                    opot.set(a, g * phi);
                }
            }
        });
}

/// Near-field partners of one leaf, structure-of-arrays.
#[derive(Default)]
struct NearBuf {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    m: Vec<f64>,
}

impl NearBuf {
    fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.m.clear();
    }
    fn push(&mut self, x: V3, m: f64) {
        self.x.push(x[0]);
        self.y.push(x[1]);
        self.z.push(x[2]);
        self.m.push(m);
    }
    /// Plain 1/r² acceleration and −1/r potential at `xa` from every partner; the particle
    /// itself (and any coincident one, r = 0) contributes nothing — its softened pair term
    /// comes from the correction.
    ///
    /// The sum runs in `LANES` independent partial sums (partner b goes to lane b mod LANES),
    /// added in a fixed order at the end: the compiler may not reorder one floating-point sum,
    /// but it vectorises independent lanes, and the result stays the same for any thread count.
    #[inline]
    fn sum(&self, xa: &V3) -> ([f64; 3], f64) {
        const LANES: usize = 8;
        let n = self.m.len();
        let full = n - n % LANES;
        let (mut ax, mut ay, mut az, mut ph) =
            ([0.0; LANES], [0.0; LANES], [0.0; LANES], [0.0; LANES]);
        let mut one = |l: usize, bx: f64, by: f64, bz: f64, m: f64| {
            let dx = xa[0] - bx;
            let dy = xa[1] - by;
            let dz = xa[2] - bz;
            let r2 = dx * dx + dy * dy + dz * dz;
            let rinv = if r2 > 0.0 { 1.0 / r2.sqrt() } else { 0.0 };
            let mr = m * rinv;
            let f = mr * rinv * rinv;
            ax[l] -= f * dx;
            ay[l] -= f * dy;
            az[l] -= f * dz;
            ph[l] -= mr;
        };
        for ((x, y), (z, m)) in self.x[..full]
            .chunks_exact(LANES)
            .zip(self.y[..full].chunks_exact(LANES))
            .zip(
                self.z[..full]
                    .chunks_exact(LANES)
                    .zip(self.m[..full].chunks_exact(LANES)),
            )
        {
            for l in 0..LANES {
                one(l, x[l], y[l], z[l], m[l]);
            }
        }
        for b in full..n {
            one(b - full, self.x[b], self.y[b], self.z[b], self.m[b]);
        }
        let total = |v: [f64; LANES]| v.iter().sum::<f64>();
        ([total(ax), total(ay), total(az)], total(ph))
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
                    if r == 0.0 || (r >= 2.0 * p.h[a] && r >= 2.0 * p.h[b]) {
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
