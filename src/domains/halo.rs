//! The hydro halo of each domain: the particles of other domains that its own particles'
//! sums reach. The density solve gathers over 2h_a of each particle a (R h_a, R the
//! kernel's support radius), the forces over R max(h_a, h_b) (Price 2012 eq. 35 sums both
//! kernels), so a domain needs every other particle b with |r_ab| < R max(h_a, h_b) for one
//! of its a; of those, the ones within R h_a are already needed for the density solve.
//! Counted pair by pair on a real state (exact, not a surface estimate).

use super::owners;
use crate::boundary::Domain;
use crate::particles::Particles;
use crate::tree::{Tree, candidates};
use rayon::prelude::*;
use std::ops::Range;

/// What one domain imports for its hydro.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Halo {
    /// Particles of other domains within R max(h_a, h_b) of one of this domain's (the
    /// force pass's halo; it holds the density solve's).
    pub force: u64,
    /// Of those, the ones within R h_a of one of this domain's a (the density solve's).
    pub density: u64,
    /// How many domains it receives from.
    pub partners: u64,
}

/// What one domain must receive for its hydro: the particles of other domains it needs for
/// its forces, ascending (so in the order of their domains, each domain's run ascending), and
/// for each whether its density solve needs it already (the first exchange of a step; the
/// rest follow with the force pass's).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Import {
    pub force: Vec<u32>,
    pub density: Vec<bool>,
}

/// Each domain's import list. `p` and `tree` in tree order with h_max refitted
/// (`Tree::refit`), `ranges` the domains (covering every particle in order), `radkern` the
/// kernel's support radius in units of h.
pub fn imports(
    p: &Particles,
    dom: &Domain,
    tree: &Tree,
    ranges: &[Range<usize>],
    radkern: f64,
) -> Vec<Import> {
    let n = p.len();
    let r = ranges.len();
    let own = owners(ranges, n);
    // each leaf in turn as the source: which other domains need each of its particles (the
    // leaves in order, and rayon's reduce keeps that order, so every list comes ascending)
    tree.leaves
        .par_iter()
        .fold(
            || {
                (
                    vec![Import::default(); r],
                    (Vec::new(), Vec::new(), Vec::new()),
                )
            },
            |(mut lists, (mut stack, mut cand, mut need)), &l| {
                let nd = &tree.nodes[l as usize];
                let home = own[nd.start as usize];
                let c = nd.centre();
                let hw = nd.half();
                candidates(
                    tree,
                    dom,
                    &c,
                    &hw,
                    radkern * nd.hmax,
                    radkern,
                    &mut stack,
                    &mut cand,
                );
                // the candidates come in particle order: all at home when the first and the
                // last are (the domains are contiguous ranges)
                match (cand.first(), cand.last()) {
                    (Some(&f), Some(&e)) if own[f as usize] != home || own[e as usize] != home => {}
                    _ => return (lists, (stack, cand, need)),
                }
                for b in nd.start as usize..(nd.start + nd.count) as usize {
                    let hb = p.h[b];
                    if hb <= 0.0 {
                        continue;
                    }
                    need.clear();
                    for &a in &cand {
                        let a = a as usize;
                        let (oa, ha) = (own[a], p.h[a]);
                        if oa == home || ha <= 0.0 {
                            continue;
                        }
                        let d = dom.sep(&p.pos[a], &p.pos[b]);
                        let r2 = d.norm_squared();
                        let reach = radkern * ha.max(hb);
                        if r2 < reach * reach {
                            let gather = r2 < (radkern * ha) * (radkern * ha);
                            need.push((oa, gather));
                        }
                    }
                    // each needing domain once; needed for density if any of its a gathers b
                    need.sort_unstable_by_key(|&(q, g)| (q, !g));
                    need.dedup_by_key(|x| x.0);
                    for &(q, g) in &need {
                        let list = &mut lists[q as usize];
                        list.force.push(b as u32);
                        list.density.push(g);
                    }
                }
                (lists, (stack, cand, need))
            },
        )
        .map(|(lists, _)| lists)
        .reduce(
            || vec![Import::default(); r],
            |mut a, b| {
                for (x, y) in a.iter_mut().zip(b) {
                    x.force.extend(y.force);
                    x.density.extend(y.density);
                }
                a
            },
        )
}

/// Each domain's halo, counted from [`imports`].
pub fn count(
    p: &Particles,
    dom: &Domain,
    tree: &Tree,
    ranges: &[Range<usize>],
    radkern: f64,
) -> Vec<Halo> {
    let own = owners(ranges, p.len());
    imports(p, dom, tree, ranges, radkern)
        .iter()
        .map(|im| {
            // the list is ascending and the domains contiguous: one run per sending domain
            let mut from: Vec<u32> = im.force.iter().map(|&b| own[b as usize]).collect();
            from.dedup();
            Halo {
                force: im.force.len() as u64,
                density: im.density.iter().filter(|&&g| g).count() as u64,
                partners: from.len() as u64,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domains::{even_cuts, split_leaves};
    use crate::particles::V3;

    /// A 32 × 8 × 8 lattice of unit spacing cut in two across x (the tree's first median
    /// split): with h = 1.2 (2h = 2.4) each half needs the other's two nearest layers.
    #[test]
    fn two_halves_of_a_lattice_need_each_others_two_nearest_layers() {
        let mut p = Particles::default();
        p.massoftype[0] = 1.0;
        for i in 0..32 {
            for j in 0..8 {
                for k in 0..8 {
                    let x = V3::new(i as f64, j as f64, k as f64);
                    p.push(x, V3::zeros(), 1.2, crate::particles::IGAS);
                }
            }
        }
        let (mut tree, order) = Tree::build(&p.pos);
        p.permute(&order);
        tree.refit(&p.pos, &p.h);
        let w = vec![1.0; tree.leaves.len()];
        let ranges = split_leaves(&tree, p.len(), &w, &even_cuts(2));
        assert_eq!(ranges[0].len(), 1024);
        let dom = Domain::open();
        let halo = count(&p, &dom, &tree, &ranges, 2.0);
        let want = Halo {
            force: 128,
            density: 128,
            partners: 1,
        };
        assert_eq!(halo, vec![want; 2]);
        // h = 2 in the upper half (x ≥ 16): its kernels reach 3 layers into the lower half,
        // which needs those 3 for its forces but only its own 2h = 2.4 for its densities
        for i in 0..p.len() {
            if p.pos[i].x >= 16.0 {
                p.h[i] = 2.0;
            }
        }
        tree.refit(&p.pos, &p.h);
        let halo = count(&p, &dom, &tree, &ranges, 2.0);
        let (lower, upper) = if p.pos[ranges[0].start].x < 16.0 {
            (0, 1)
        } else {
            (1, 0)
        };
        assert_eq!(
            halo[lower],
            Halo {
                force: 192,
                density: 128,
                partners: 1
            }
        );
        assert_eq!(
            halo[upper],
            Halo {
                force: 192,
                density: 192,
                partners: 1
            }
        );
        // one domain: nothing to import
        let one = count(
            &p,
            &dom,
            &tree,
            &split_leaves(&tree, p.len(), &w, &even_cuts(1)),
            2.0,
        );
        assert_eq!(one, vec![Halo::default()]);
    }

    /// The import lists against every pair of particles, in a periodic box with h varying
    /// fourfold: exactly the particles within either kernel, ascending.
    #[test]
    fn imports_are_every_particle_within_either_kernel() {
        let mut rng = crate::rng::XorShift(0x5DEE_CE66_D1CE_4E5B);
        let mut p = Particles::default();
        p.massoftype[0] = 1.0;
        for _ in 0..3000 {
            let x = V3::new(rng.next_f64(), rng.next_f64(), rng.next_f64());
            let h = 0.03 + 0.09 * rng.next_f64();
            p.push(x, V3::zeros(), h, crate::particles::IGAS);
        }
        let (mut tree, order) = Tree::build(&p.pos);
        p.permute(&order);
        tree.refit(&p.pos, &p.h);
        let mut dom = Domain::open();
        dom.min = V3::zeros();
        dom.max = V3::new(1.0, 1.0, 1.0);
        dom.periodic = [true; 3];
        let w = vec![1.0; tree.leaves.len()];
        for r in [3, 5] {
            let ranges = split_leaves(&tree, p.len(), &w, &even_cuts(r));
            let got = imports(&p, &dom, &tree, &ranges, 2.0);
            let own = crate::domains::owners(&ranges, p.len());
            for (q, d) in ranges.iter().enumerate() {
                let mut want = Import::default();
                for (b, &ob) in own.iter().enumerate() {
                    if ob as usize == q {
                        continue;
                    }
                    let (mut force, mut density) = (false, false);
                    for a in d.clone() {
                        let r2 = dom.sep(&p.pos[a], &p.pos[b]).norm_squared();
                        let reach = 2.0 * p.h[a].max(p.h[b]);
                        force |= r2 < reach * reach;
                        density |= r2 < 4.0 * p.h[a] * p.h[a];
                    }
                    if force {
                        want.force.push(b as u32);
                        want.density.push(density);
                    }
                }
                assert!(!want.force.is_empty());
                assert_eq!(got[q], want, "{r} domains, domain {q}");
            }
        }
    }
}
