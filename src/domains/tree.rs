//! The kd-tree built across ranks that each hold only some of the particles (issue 18, the
//! distributed-memory stage): the same tree, node for node, as [`Tree::build`] on one rank
//! holding them all, with each rank ending up holding a contiguous run of its particles.
//!
//! The one-rank build splits each node at the median of its particles along the longest axis
//! of their box, ties broken by the particles' index before the build. Here a particle's
//! index is its global one (`gidx`: its place in the one-rank array), so the same key orders
//! the same particles alike, and the tree is the same whatever the ranks hold:
//! - **The top** (the first `depth` levels, down to ≥ [`UNITS_PER_RANK`] × R subtrees) is
//!   built collectively, one level at a time: every node's box by one minimum-reduction, and
//!   its exact median by a radix selection on the 128-bit key (the axis coordinate's ordered
//!   bits, then gidx), one integer sum of byte histograms per byte of key — no particle moves.
//! - **The units** (the subtrees below the top, in tree order) are cut into R contiguous runs
//!   of even weight (the caller's per-particle cost, in integers so that every rank sums it
//!   to the same bits), and each particle is sent to the rank owning its unit.
//! - **Below**, each rank builds its units alone with the one-rank code, its particles
//!   ordered by gidx, so its ties break as the one-rank build's. (That build puts each leaf's
//!   particles in index order, so the in-leaf order is canonical too.)
//!
//! Node indices and particle starts are the one-rank tree's (its layout is fixed by the
//! counts alone), so a rank's nodes are one contiguous range of the global node array.

use super::comm::{Collective, as_bytes, from_bytes};
use crate::particles::V3;
use crate::tree::{LEAF_SIZE, Node, build_rec, node_count};

/// Subtrees per rank below the collective top: enough to cut even runs of work from.
pub const UNITS_PER_RANK: usize = 8;

/// A subtree below the collective top, built by the rank that owns it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unit {
    /// Its root's global node index.
    pub node: u32,
    /// Its particles' global range in tree order.
    pub start: u64,
    pub count: u64,
    /// The rank that holds it.
    pub owner: u32,
}

/// One rank's part of a tree built across ranks.
pub struct Distributed {
    /// Particles on all ranks.
    pub n_total: u64,
    /// This rank holds the particles `first .. first + n_local` of the global tree order.
    pub first: u64,
    pub n_local: usize,
    /// This rank's nodes are global nodes `node_lo .. node_lo + nodes.len()` (their units'
    /// subtrees and the top nodes between them; `start` fields global).
    pub node_lo: u32,
    pub nodes: Vec<Node>,
    /// The collective top, the same on every rank: (global node index, node), in tree order.
    pub top: Vec<(u32, Node)>,
    /// Every rank's units, in tree order.
    pub units: Vec<Unit>,
    /// Where each particle this rank held before the build goes.
    dest: Vec<u32>,
    /// After the exchange: this rank's particle k is entry `order[k]` of what it received
    /// (each sender's particles in the sender's old order, senders in rank order).
    order: Vec<u32>,
}

/// The order-preserving unsigned image of `f64::total_cmp`.
fn ordered_bits(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 { !b } else { b | (1 << 63) }
}

/// A node of the top still being split: its global index, particles, depth.
#[derive(Clone, Copy)]
struct Front {
    node: u32,
    start: u64,
    count: u64,
    depth: u32,
}

/// Levels of the collective top for `r` ranks: the least with 2^depth ≥ UNITS_PER_RANK × r.
fn top_depth(r: usize) -> u32 {
    (UNITS_PER_RANK * r).next_power_of_two().trailing_zeros()
}

/// The key of rank `want[j]` (0-based) among the keys of each node j's particles, held across
/// the ranks (`of[i]`: particle i's node, or `u32::MAX` for none): a radix selection, one byte
/// a round from the top, the histogram of the candidates' next byte summed over the ranks.
/// A node whose selected bytes so far leave one candidate in the whole run is done: when
/// every node is, the candidates' keys are summed across the ranks (each held by one rank,
/// the others adding zero) — a few rounds for distinct coordinates instead of sixteen.
fn select<C: Collective>(c: &C, keys: &[u128], of: &[u32], want: &[u64]) -> Vec<u128> {
    const BITS: u32 = 8;
    const BUCKETS: usize = 1 << BITS;
    const OPEN: u32 = u32::MAX;
    let m = want.len();
    let mut prefix = vec![0u128; m];
    let mut rest = want.to_vec();
    let mut hist = vec![0u64; BUCKETS * m];
    // for a node done: the shift below which its one candidate's key is not yet known
    let mut done_at = vec![OPEN; m];
    let mut open = m;
    for round in 0..128 / BITS {
        if open == 0 {
            break;
        }
        let shift = 128 - BITS * (round + 1);
        hist.fill(0);
        for (&key, &j) in keys.iter().zip(of) {
            if j == u32::MAX || done_at[j as usize] != OPEN {
                continue;
            }
            let j = j as usize;
            // a candidate: the bytes above this round's are the selected ones so far
            if round == 0 || key >> (shift + BITS) == prefix[j] >> (shift + BITS) {
                hist[BUCKETS * j + ((key >> shift) as usize & (BUCKETS - 1))] += 1;
            }
        }
        c.sum_u64(&mut hist);
        for j in 0..m {
            if done_at[j] != OPEN {
                continue;
            }
            let h = &hist[BUCKETS * j..BUCKETS * (j + 1)];
            let mut b = 0;
            while rest[j] >= h[b] {
                rest[j] -= h[b];
                b += 1;
            }
            prefix[j] |= (b as u128) << shift;
            if h[b] == 1 && shift > 0 {
                done_at[j] = shift;
                open -= 1;
            }
        }
    }
    if done_at.iter().any(|&s| s != OPEN) {
        // the done nodes' one candidate each, from the rank that holds it
        let mut got = vec![0u64; 2 * m];
        for (&key, &j) in keys.iter().zip(of) {
            if j == u32::MAX {
                continue;
            }
            let j = j as usize;
            let s = done_at[j];
            if s != OPEN && key >> s == prefix[j] >> s {
                got[2 * j] = (key >> 64) as u64;
                got[2 * j + 1] = key as u64;
            }
        }
        c.sum_u64(&mut got);
        for j in 0..m {
            if done_at[j] != OPEN {
                prefix[j] = (u128::from(got[2 * j]) << 64) | u128::from(got[2 * j + 1]);
            }
        }
    }
    prefix
}

/// Build the tree over every rank's particles: `pos` this rank's, `gidx` their global indices
/// (distinct, the order of a one-rank run's array), `w` their costs (for cutting the work into
/// even runs; all zero counts particles). Collective.
pub fn build<C: Collective>(
    c: &C,
    pos: &[V3],
    gidx: &[u64],
    w: &[u64],
    cuts: &[f64],
) -> Distributed {
    const SETTLED: u32 = u32::MAX;
    let r = c.size();
    let nloc = pos.len();
    let mut tot = [nloc as u64, w.iter().sum()];
    c.sum_u64(&mut tot);
    let [n, wsum] = tot;
    let depth = top_depth(r);

    // the top, one level at a time; `of[i]`: particle i's node in `front`, until it settles
    // in a unit (whose first particle `unit_start[i]` names it)
    let mut front = Vec::new();
    if n > 0 {
        front.push(Front {
            node: 0,
            start: 0,
            count: n,
            depth: 0,
        });
    }
    let mut of = vec![0u32; nloc];
    let mut unit_start = vec![0u64; nloc];
    let mut top = Vec::new();
    let mut units: Vec<Unit> = Vec::new();
    while !front.is_empty() {
        // the boxes of the nodes: minima of x and of −x
        let mut bb = vec![f64::INFINITY; 6 * front.len()];
        for (p, &j) in pos.iter().zip(&of) {
            if j == SETTLED {
                continue;
            }
            let b = &mut bb[6 * j as usize..6 * j as usize + 6];
            for k in 0..3 {
                b[k] = b[k].min(p[k]);
                b[3 + k] = b[3 + k].min(-p[k]);
            }
        }
        c.min_f64(&mut bb);
        // nodes to split: their medians along their longest axes; the rest become units
        let mut slot = vec![SETTLED; front.len()];
        let mut axis = Vec::new();
        let mut want = Vec::new();
        for (j, f) in front.iter().enumerate() {
            if f.count as usize > LEAF_SIZE && f.depth < depth {
                let b = &bb[6 * j..6 * j + 6];
                let ext = |k: usize| -b[3 + k] - b[k];
                let mut a = 0;
                for k in 1..3 {
                    if ext(k) > ext(a) {
                        a = k;
                    }
                }
                slot[j] = axis.len() as u32;
                axis.push(a);
                want.push(f.count / 2);
            } else {
                units.push(Unit {
                    node: f.node,
                    start: f.start,
                    count: f.count,
                    owner: 0,
                });
            }
        }
        // each particle's split (or SETTLED) and its key there
        let (sel, keys): (Vec<u32>, Vec<u128>) = (0..nloc)
            .map(|i| {
                let s = if of[i] == SETTLED {
                    SETTLED
                } else {
                    slot[of[i] as usize]
                };
                if s == SETTLED {
                    return (SETTLED, 0);
                }
                let a = axis[s as usize];
                let key = (u128::from(ordered_bits(pos[i][a])) << 64) | u128::from(gidx[i]);
                (s, key)
            })
            .collect();
        let pivot = select(c, &keys, &sel, &want);
        // the next level: the split nodes' children, in tree order
        let mut next = Vec::new();
        let mut child = vec![SETTLED; front.len()];
        for (j, f) in front.iter().enumerate() {
            if slot[j] == SETTLED {
                continue;
            }
            let b = &bb[6 * j..6 * j + 6];
            let mid = f.count / 2;
            let right = f.node + 1 + node_count(mid as usize) as u32;
            top.push((
                f.node,
                Node {
                    lo: [b[0], b[1], b[2]],
                    hi: [-b[3], -b[4], -b[5]],
                    start: f.start as u32,
                    count: f.count as u32,
                    right,
                    hmax: 0.0,
                },
            ));
            child[j] = next.len() as u32;
            for (node, start, count) in [
                (f.node + 1, f.start, mid),
                (right, f.start + mid, f.count - mid),
            ] {
                next.push(Front {
                    node,
                    start,
                    count,
                    depth: f.depth + 1,
                });
            }
        }
        for i in 0..nloc {
            if of[i] == SETTLED {
                continue;
            }
            let j = of[i] as usize;
            if sel[i] == SETTLED {
                unit_start[i] = front[j].start;
                of[i] = SETTLED;
            } else {
                // the median itself and above go right (the left child holds count / 2)
                of[i] = child[j] + u32::from(keys[i] >= pivot[sel[i] as usize]);
            }
        }
        front = next;
    }
    top.sort_unstable_by_key(|t| t.0);
    units.sort_unstable_by_key(|u| u.start);

    // the units' weights, and their owners: runs of even weight
    let unit_of = |s: u64| units.partition_point(|u| u.start < s) as u32;
    let of_unit: Vec<u32> = unit_start.iter().map(|&s| unit_of(s)).collect();
    let by_count = wsum == 0;
    let mut uw = vec![0u64; units.len()];
    for (i, &u) in of_unit.iter().enumerate() {
        uw[u as usize] += if by_count { 1 } else { w[i] };
    }
    c.sum_u64(&mut uw);
    let total: u64 = uw.iter().sum();
    let mut acc = 0u128;
    let mut q = 0usize;
    // (even cuts in integers, so that every rank sums alike; measured ones, the same on
    // every rank, as fractions of the total)
    let even = cuts.len() != r + 1;
    let reaches = |acc: u128, q: usize| {
        if even {
            acc * r as u128 >= u128::from(total) * q as u128
        } else {
            acc as f64 >= cuts[q] * total as f64
        }
    };
    for (u, &wu) in units.iter_mut().zip(&uw) {
        // rank q + 1 starts at the first unit the running weight reaches cut q + 1 (of
        // (q + 1) / R of the total, where even) at
        while q + 1 < r && reaches(acc, q + 1) {
            q += 1;
        }
        u.owner = q as u32;
        acc += u128::from(wu);
    }

    // the particles to their units' owners, ordered by unit, then gidx
    let dest: Vec<u32> = of_unit.iter().map(|&u| units[u as usize].owner).collect();
    let got = scatter(c, &dest, &[of_unit.as_slice()]);
    let got_unit = &got[0];
    let got_g = scatter_as(c, &dest, gidx);
    let mut order: Vec<u32> = (0..got_g.len() as u32).collect();
    order.sort_unstable_by_key(|&k| (got_unit[k as usize], got_g[k as usize]));
    let got_pos = scatter_as(c, &dest, pos);
    let mine: Vec<V3> = order.iter().map(|&k| got_pos[k as usize]).collect();

    // this rank's units, built alone; the top nodes among them filled in
    let me = c.rank() as u32;
    let (ua, ub) = (
        units.partition_point(|u| u.owner < me),
        units.partition_point(|u| u.owner <= me),
    );
    let (first, node_lo, node_hi) = if ua < ub {
        let last = &units[ub - 1];
        (
            units[ua].start,
            units[ua].node,
            last.node + node_count(last.count as usize) as u32,
        )
    } else {
        let at = units.get(ua).map_or(n, |u| u.start);
        (at, 0, 0)
    };
    let mut nodes = vec![Node::default(); (node_hi - node_lo) as usize];
    for (g, nd) in &top {
        if (node_lo..node_hi).contains(g) {
            nodes[(g - node_lo) as usize] = *nd;
        }
    }
    let mut idx: Vec<u32> = (0..mine.len() as u32).collect();
    for u in &units[ua..ub] {
        let a = (u.start - first) as usize;
        let b = a + u.count as usize;
        let k = (u.node - node_lo) as usize;
        let sub = &mut nodes[k..k + node_count(u.count as usize)];
        build_rec(
            &mine,
            &mut idx[a..b],
            sub,
            u.start as usize,
            u.node as usize,
        );
    }
    let order: Vec<u32> = idx.iter().map(|&k| order[k as usize]).collect();
    Distributed {
        n_total: n,
        first,
        n_local: order.len(),
        node_lo,
        nodes,
        top,
        units,
        dest,
        order,
    }
}

/// Send each of this rank's entries `v[i]` to rank `dest[i]`; returns what this rank got,
/// senders in rank order, each sender's entries in its order.
fn scatter_as<C: Collective, T: Copy>(c: &C, dest: &[u32], v: &[T]) -> Vec<T> {
    let mut send = vec![Vec::new(); c.size()];
    for (x, &q) in v.iter().zip(dest) {
        send[q as usize].extend_from_slice(as_bytes(std::slice::from_ref(x)));
    }
    c.all_to_all(&send)
        .iter()
        .flat_map(|b| from_bytes::<T>(b))
        .collect()
}

/// [`scatter_as`] of several u32 arrays.
fn scatter<C: Collective>(c: &C, dest: &[u32], vs: &[&[u32]]) -> Vec<Vec<u32>> {
    vs.iter().map(|v| scatter_as(c, dest, v)).collect()
}

impl Distributed {
    /// This rank's values of a per-particle array after the build, from its values before
    /// (collective: every rank sends its particles' values to their new owners).
    pub fn migrate<C: Collective, T: Copy>(&self, c: &C, v: &[T]) -> Vec<T> {
        let got = scatter_as(c, &self.dest, v);
        self.order.iter().map(|&k| got[k as usize]).collect()
    }
}

/// For tests on thread-ranks: the particles `pos`, `h` dealt round the ranks (particle i to
/// rank i mod R), the tree built across them and each rank's own particles moved to it.
#[cfg(test)]
pub(crate) fn dealt_round<C: Collective>(
    c: &C,
    pos: &[V3],
    h: &[f64],
) -> (Distributed, Vec<V3>, Vec<f64>) {
    let r = c.size();
    let mine: Vec<usize> = (0..pos.len()).filter(|&i| i % r == c.rank()).collect();
    let p: Vec<V3> = mine.iter().map(|&i| pos[i]).collect();
    let g: Vec<u64> = mine.iter().map(|&i| i as u64).collect();
    let hh: Vec<f64> = mine.iter().map(|&i| h[i]).collect();
    let d = build(c, &p, &g, &vec![1; p.len()], &[]);
    let (p, hh) = (d.migrate(c, &p), d.migrate(c, &hh));
    (d, p, hh)
}

#[cfg(test)]
mod tests {
    use super::super::comm::on_threads;
    use super::*;
    use crate::tree::Tree;

    /// The distributed build on `r` thread-ranks, the particles dealt out by `deal`, against
    /// the one-rank build over all of them (in gidx order).
    fn agrees(pos: &[V3], r: usize, deal: impl Fn(usize) -> usize + Sync) {
        agrees_cut(pos, r, deal, &[]);
    }

    /// [`agrees`] with the work cut at `cuts` (R + 1 fractions; even where empty).
    fn agrees_cut(pos: &[V3], r: usize, deal: impl Fn(usize) -> usize + Sync, cuts: &[f64]) {
        let n = pos.len();
        let (serial, order) = Tree::build(pos);
        let w: Vec<u64> = (0..n as u64).map(|g| 1 + g % 7).collect();
        let parts = on_threads(r, |c| {
            let mine: Vec<usize> = (0..n).filter(|&i| deal(i) == c.rank()).collect();
            let p: Vec<V3> = mine.iter().map(|&i| pos[i]).collect();
            let g: Vec<u64> = mine.iter().map(|&i| i as u64).collect();
            let wl: Vec<u64> = mine.iter().map(|&i| w[i]).collect();
            let d = build(c, &p, &g, &wl, cuts);
            let g_after = d.migrate(c, &g);
            let w_after: u64 = d.migrate(c, &wl).iter().sum();
            (d, g_after, w_after)
        });
        let mut next = 0u64;
        let wmax_unit = parts[0]
            .0
            .units
            .iter()
            .map(|u| {
                (u.start..u.start + u.count)
                    .map(|g| w[order[g as usize] as usize])
                    .sum::<u64>()
            })
            .max()
            .unwrap_or(0);
        let wtotal: u64 = w.iter().sum();
        for (q, (d, g_after, w_after)) in parts.iter().enumerate() {
            assert_eq!(d.n_total, n as u64);
            assert_eq!(d.first, next, "rank {q} of {r}: contiguous runs");
            next += d.n_local as u64;
            assert_eq!(d.units, parts[0].0.units, "rank {q}: the same units");
            let want: Vec<u64> = order[d.first as usize..next as usize]
                .iter()
                .map(|&k| k as u64)
                .collect();
            assert_eq!(g_after, &want, "rank {q} of {r}: the one-rank order");
            for (k, nd) in d.nodes.iter().enumerate() {
                let s = &serial.nodes[d.node_lo as usize + k];
                assert_eq!(
                    (nd.lo, nd.hi, nd.start, nd.count, nd.right),
                    (s.lo, s.hi, s.start, s.count, s.right),
                    "rank {q} of {r}: node {}",
                    d.node_lo as usize + k
                );
            }
            // even work (or the cuts' share of it), to within a unit
            let even = match cuts {
                [] => wtotal / r as u64,
                c => ((c[q + 1] - c[q]) * wtotal as f64) as u64,
            };
            assert!(
                w_after.abs_diff(even) <= wmax_unit + 1,
                "rank {q} of {r}: weight {w_after} against {even} (units up to {wmax_unit})"
            );
        }
        assert_eq!(next, n as u64);
        // every node of the one-rank tree is on one rank or in the top, once
        let mut seen = vec![0u32; serial.nodes.len()];
        for p in &parts {
            let lo = p.0.node_lo as usize;
            seen[lo..lo + p.0.nodes.len()]
                .iter_mut()
                .for_each(|s| *s += 1);
        }
        for (g, nd) in &parts[0].0.top {
            let s = &serial.nodes[*g as usize];
            assert_eq!(
                (nd.lo, nd.hi, nd.start, nd.count, nd.right),
                (s.lo, s.hi, s.start, s.count, s.right)
            );
            seen[*g as usize] = seen[*g as usize].max(1);
        }
        assert!(seen.iter().all(|&s| s == 1), "{r} ranks: {seen:?}");
    }

    fn random(n: usize, seed: u64) -> Vec<V3> {
        let mut rng = crate::rng::XorShift(seed);
        (0..n)
            .map(|_| V3::new(rng.next_f64(), 2.0 * rng.next_f64(), rng.next_f64() - 0.5))
            .collect()
    }

    #[test]
    fn the_same_tree_as_one_rank_on_random_points() {
        for (n, r) in [
            (0, 2),
            (5, 3),
            (30, 2),
            (1000, 1),
            (1000, 4),
            (20_000, 3),
            (20_000, 7),
        ] {
            let pos = random(n, 0x9E37_79B9_7F4A_7C15 ^ n as u64);
            agrees(&pos, r, |i| (i * 2_654_435_761) % r);
        }
    }

    /// Cuts moved on measured time give each rank its share of the work, and the same tree.
    #[test]
    fn uneven_cuts_share_the_work_as_asked_and_keep_the_tree() {
        let pos = random(20_000, 7);
        agrees_cut(&pos, 2, |i| i % 2, &[0.0, 0.7, 1.0]);
        agrees_cut(&pos, 3, |i| i % 3, &[0.0, 0.2, 0.35, 1.0]);
    }

    #[test]
    fn the_same_tree_as_one_rank_on_a_lattice_full_of_ties() {
        // a cubic lattice: every split has many particles at the median coordinate
        let m = 17;
        let pos: Vec<V3> = (0..m * m * m)
            .map(|i| V3::new((i % m) as f64, ((i / m) % m) as f64, (i / (m * m)) as f64))
            .collect();
        for r in [2, 4, 5] {
            // dealt in blocks, and then dealt round
            agrees(&pos, r, |i| i * r / pos.len());
            agrees(&pos, r, |i| i % r);
        }
    }
}
