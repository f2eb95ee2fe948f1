//! Node moments for the gravity tree: mass, centre of mass, second and third moments
//! Q = Σ m (x−z)(x−z), O = Σ m (x−z)(x−z)(x−z) (traceful; only the traceless parts act), the radius r_max enclosing the node's particles
//! about its centre of mass, and h_max. Built bottom-up over the kd-tree with the parallel-axis
//! theorem.

use crate::particles::Particles;
use crate::tree::Tree;
use rayon::prelude::*;

#[derive(Clone, Copy, Debug, Default)]
pub struct Moments {
    pub m: f64,
    pub z: [f64; 3],
    pub q: [[f64; 3]; 3],
    /// Third moment O = Σ m (x−z)(x−z)(x−z).
    pub o: [[[f64; 3]; 3]; 3],
    pub rmax: f64,
    pub hmax: f64,
}

pub fn build(tree: &Tree, p: &Particles) -> Vec<Moments> {
    let mut mom = vec![Moments::default(); tree.nodes.len()];
    let leaf: Vec<Moments> = tree
        .leaves
        .par_iter()
        .map(|&k| {
            let nd = &tree.nodes[k as usize];
            let range = nd.start as usize..(nd.start + nd.count) as usize;
            let mut mm = Moments::default();
            for i in range.clone() {
                if p.h[i] <= 0.0 {
                    continue;
                }
                let m = p.mass(i);
                mm.m += m;
                for d in 0..3 {
                    mm.z[d] += m * p.pos[i][d];
                }
                mm.hmax = mm.hmax.max(p.h[i]);
            }
            if mm.m > 0.0 {
                mm.z.iter_mut().for_each(|z| *z /= mm.m);
            } else {
                mm.z = nd.centre();
            }
            for i in range {
                if p.h[i] <= 0.0 {
                    continue;
                }
                let m = p.mass(i);
                let d = [
                    p.pos[i][0] - mm.z[0],
                    p.pos[i][1] - mm.z[1],
                    p.pos[i][2] - mm.z[2],
                ];
                for a in 0..3 {
                    for b in 0..3 {
                        mm.q[a][b] += m * d[a] * d[b];
                        for c in 0..3 {
                            mm.o[a][b][c] += m * d[a] * d[b] * d[c];
                        }
                    }
                }
                mm.rmax = mm
                    .rmax
                    .max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
            }
            mm
        })
        .collect();
    for (&k, m) in tree.leaves.iter().zip(leaf) {
        mom[k as usize] = m;
    }
    for k in (0..tree.nodes.len()).rev() {
        let nd = &tree.nodes[k];
        if nd.is_leaf() {
            continue;
        }
        let (l, r) = (mom[k + 1], mom[nd.right as usize]);
        let mut mm = Moments {
            m: l.m + r.m,
            hmax: l.hmax.max(r.hmax),
            ..Default::default()
        };
        if mm.m > 0.0 {
            for d in 0..3 {
                mm.z[d] = (l.m * l.z[d] + r.m * r.z[d]) / mm.m;
            }
        } else {
            mm.z = nd.centre();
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
                    for e in 0..3 {
                        mm.o[a][b][e] += c.o[a][b][e]
                            + c.q[a][b] * d[e]
                            + c.q[a][e] * d[b]
                            + c.q[b][e] * d[a]
                            + c.m * d[a] * d[b] * d[e];
                    }
                }
            }
            mm.rmax = mm
                .rmax
                .max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() + c.rmax);
        }
        mom[k] = mm;
    }
    mom
}
