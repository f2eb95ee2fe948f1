//! A rank's own view of the tree built across ranks ([`super::tree::build`]): the global
//! tree's top, every rank's units (as summaries), this rank's own subtrees in full, and those
//! parts of other ranks' subtrees that its kernels reach — their nodes down to the leaves in
//! reach, whose particles are imported (the hydro halo). What is not imported is a *stub*: a
//! leaf with its box and h_max but no particles.
//!
//! The local nodes are the global tree's in the same (depth-first) order, and the local
//! particles — the imported and the own — are in ascending global order, so a walk of this
//! tree visits what the one-rank walk visits, in the same order: a neighbour search gives the
//! one-rank candidate list, and the sums over it are the same, bit for bit. A walk that comes
//! within reach of a stub has not been given everything ([`Local::reaches_stub`]): the density
//! solve's h has grown past what the halo was chosen for, and the halo must be widened.
//!
//! Which of its nodes each other rank needs, a rank decides itself, from that rank's
//! summaries: the boxes and h_max of its nodes [`REACH_DEPTH`] levels below its units. A node
//! is opened for rank A if it is within R g max(h_max(U), h_max(node)) of one of those nodes U
//! of A (R the kernel's support radius, g ≥ 1 a margin for h to grow): the reach of the density
//! gather (R h_a) and of the symmetric force pass (R h_b) from anywhere in U. Of an opened leaf
//! only the particles b within R g max(h_max(U), h_b) of such a U are sent: every particle a
//! search from A can keep (a leaf's candidates are whole leaves filtered by that reach), so the
//! filtered candidate lists are the one-rank ones, in the same order. A leaf sent in part is
//! *partial*: a search beyond the reach it was chosen for must not come near it (as near a
//! stub), and the gravity walk asks its owner for its particles.

use super::comm::{Collective, all_gather, as_bytes, from_bytes};
use super::tree::Distributed;
use crate::boundary::Domain;
use crate::particles::V3;
use crate::tree::{Node, Tree, box_gap2, node_count, point_box_gap2};
use std::ops::Range;

/// A node as sent between ranks (global indices; no padding, so its bytes are all defined).
#[derive(Clone, Copy, Debug, Default)]
struct Rec {
    lo: [f64; 3],
    hi: [f64; 3],
    hmax: f64,
    g: u32,
    start: u32,
    count: u32,
    right: u32,
    kind: u32,
    /// Of an opened leaf sent to another rank: bit j set if its particle `start + j` is sent
    /// (the particles within reach); [`WHOLE`] for all.
    sent: u32,
}

/// [`Rec::sent`] of a node sent whole (or not a leaf).
const WHOLE: u32 = u32::MAX;

/// Levels below each unit at which its boxes are given to the other ranks for them to
/// choose its halo from.
const REACH_DEPTH: u32 = 4;

/// Opened: its children are sent too (internal) or its particles (a leaf).
const OPEN: u32 = 0;
/// Not opened: box and h_max only.
const STUB: u32 = 1;

impl Rec {
    fn of(g: u32, nd: &Node, kind: u32) -> Rec {
        Rec {
            lo: nd.lo,
            hi: nd.hi,
            hmax: nd.hmax,
            g,
            start: nd.start,
            count: nd.count,
            right: nd.right,
            kind,
            sent: WHOLE,
        }
    }
    fn node(&self) -> Node {
        Node {
            lo: self.lo,
            hi: self.hi,
            start: self.start,
            count: self.count,
            right: self.right,
            hmax: self.hmax,
        }
    }
}

/// One rank's local tree and halo.
pub struct Local {
    /// Local nodes (the global tree's, in its order; starts and children local).
    pub tree: Tree,
    /// Each local node's global index.
    pub global: Vec<u32>,
    /// Local nodes standing for remote subtrees not imported.
    pub stub: Vec<bool>,
    /// Remote leaves imported in part (the particles within reach).
    pub partial: Vec<bool>,
    /// Each local particle's global index (ascending).
    pub gidx: Vec<u64>,
    /// Where this rank's own particles are among the local ones.
    pub own: Range<usize>,
    /// Per rank: this rank's own particles (from its first) that rank imports, ascending.
    exports: Vec<Vec<u32>>,
    /// Each own particle's fine node's h_max (the node its reach was judged from): every
    /// particle not imported lay at least R × grow × that from the node's box.
    pub fine_hmax: Vec<f64>,
}

/// The bytes of one particle's entries of every array (bytes, entry size).
fn stride(arrays: &[(&mut [u8], usize)]) -> usize {
    arrays.iter().map(|a| a.1).sum()
}

/// Local particle k's entries of every array (bytes, entry size), one after the other, onto `b`.
fn put_entries(arrays: &[(&mut [u8], usize)], k: usize, b: &mut Vec<u8>) {
    for (a, sz) in arrays {
        b.extend_from_slice(&a[k * sz..(k + 1) * sz]);
    }
}

/// Local particle k's entries of every array from `entry` (as [`put_entries`] laid them out).
fn take_entries(arrays: &mut [(&mut [u8], usize)], k: usize, entry: &[u8]) {
    let mut o = 0;
    for (a, sz) in arrays.iter_mut() {
        a[k * *sz..(k + 1) * *sz].copy_from_slice(&entry[o..o + *sz]);
        o += *sz;
    }
}

impl Local {
    /// Build this rank's local tree from the distributed build `d`, its own particles'
    /// positions and smoothing lengths (in `d`'s order), for a kernel of support `radkern` h
    /// with margin `grow` ≥ 1 for h to grow. Collective.
    pub fn build<C: Collective>(
        c: &C,
        d: &Distributed,
        pos: &[V3],
        h: &[f64],
        dom: &Domain,
        radkern: f64,
        grow: f64,
    ) -> Local {
        let (me, r) = (c.rank(), c.size());
        // own subtrees refitted with h
        let mut nodes = d.nodes.clone();
        let mine: Vec<_> = d.units.iter().filter(|u| u.owner as usize == me).collect();
        for u in &mine {
            let k = (u.node - d.node_lo) as usize;
            let sub = &mut nodes[k..k + node_count(u.count as usize)];
            crate::tree::fit_subtree(sub, u.node as usize, d.first as usize, pos, h);
        }
        let own_node = |g: u32| nodes[(g - d.node_lo) as usize];
        let owner = |g: u32| {
            let k = d
                .units
                .binary_search_by_key(&g, |u| u.node)
                .expect("a unit");
            d.units[k].owner as usize
        };
        // every rank's unit summaries, to every rank
        let summary: Vec<Rec> = mine
            .iter()
            .map(|u| Rec::of(u.node, &own_node(u.node), STUB))
            .collect();
        let units: Vec<Rec> = all_gather(c, &summary);
        // and finer ones for the halo's choice: each unit's nodes REACH_DEPTH levels below
        // it (or its leaves above that), so that the reach is judged from boxes and h_max
        // of about 1/2^REACH_DEPTH of a unit (a unit's h_max may be many times its typical h)
        let mut fine = Vec::new();
        let mut fine_hmax = vec![0.0; d.n_local];
        let mut stack = Vec::new();
        for u in &mine {
            stack.push((u.node, 0));
            while let Some((g, depth)) = stack.pop() {
                let nd = own_node(g);
                if depth == REACH_DEPTH || nd.is_leaf() {
                    let a = (nd.start as u64 - d.first) as usize;
                    fine_hmax[a..a + nd.count as usize].fill(nd.hmax);
                    fine.push(Rec::of(g, &nd, STUB));
                } else {
                    stack.push((nd.right, depth + 1));
                    stack.push((g + 1, depth + 1));
                }
            }
        }
        let fine: Vec<Rec> = all_gather(c, &fine);
        // the top's h_max from its children (the top is in tree order: children after parents)
        let mut top: Vec<Rec> = d.top.iter().map(|(g, nd)| Rec::of(*g, nd, OPEN)).collect();
        let hmax_of = |top: &[Rec], g: u32| match top.binary_search_by_key(&g, |t| t.g) {
            Ok(k) => top[k].hmax,
            Err(_) => units[units.binary_search_by_key(&g, |u| u.g).expect("a unit")].hmax,
        };
        for k in (0..top.len()).rev() {
            let (l, rr) = (top[k].g + 1, top[k].right);
            top[k].hmax = hmax_of(&top, l).max(hmax_of(&top, rr));
        }

        // what each other rank needs of this one's subtrees
        let reach = |a: &Node, u: &Rec| {
            let rr = radkern * grow * u.hmax.max(a.hmax);
            let ub = u.node();
            box_gap2(dom, &a.centre(), &a.half(), &ub.centre(), &ub.half()) < rr * rr
        };
        // and of a leaf's particle (position, h) from the box of U
        let reach_of = |x: &V3, hb: f64, u: &Rec| {
            let rr = radkern * grow * u.hmax.max(hb);
            let ub = u.node();
            let d = dom.sep(x, &V3::from(ub.centre()));
            point_box_gap2(&[d[0], d[1], d[2]], &ub.half()) < rr * rr
        };
        let mut exports = vec![Vec::new(); r];
        let mut sent: Vec<Vec<Rec>> = vec![Vec::new(); r];
        // (a node's list: the indices into `theirs` of the nodes that reach it, at lo..hi of
        // `pool`; only those can reach its children, whose boxes lie in its box and whose
        // h_max is below its)
        let (mut stack, mut pool) = (Vec::new(), Vec::<u32>::new());
        for q in (0..r).filter(|&q| q != me) {
            // (a fine node's unit: the last unit at or before it in tree order)
            let unit_of = |g: u32| units[units.partition_point(|u| u.g <= g) - 1].g;
            let theirs: Vec<&Rec> = fine.iter().filter(|f| owner(unit_of(f.g)) == q).collect();
            for u in &mine {
                pool.clear();
                pool.extend(0..theirs.len() as u32);
                stack.clear();
                stack.push((u.node, 0, pool.len()));
                while let Some((g, lo, hi)) = stack.pop() {
                    let nd = own_node(g);
                    let at = pool.len();
                    for k in lo..hi {
                        let t = pool[k];
                        if reach(&nd, theirs[t as usize]) {
                            pool.push(t);
                        }
                    }
                    let near = at..pool.len();
                    if near.is_empty() {
                        sent[q].push(Rec::of(g, &nd, STUB));
                        continue;
                    }
                    let mut rec = Rec::of(g, &nd, OPEN);
                    if nd.is_leaf() {
                        let a = (nd.start as u64 - d.first) as u32;
                        if nd.count as usize > 32 {
                            exports[q].extend(a..a + nd.count);
                        } else {
                            // the particles within reach of q's nodes that reach the leaf
                            rec.sent = 0;
                            for j in 0..nd.count {
                                let b = (a + j) as usize;
                                let by =
                                    |&t: &u32| reach_of(&pos[b], h[b].abs(), theirs[t as usize]);
                                if pool[near.clone()].iter().any(by) {
                                    rec.sent |= 1 << j;
                                    exports[q].push(a + j);
                                }
                            }
                        }
                        sent[q].push(rec);
                    } else {
                        sent[q].push(rec);
                        stack.push((nd.right, near.start, near.end));
                        stack.push((g + 1, near.start, near.end));
                    }
                }
            }
        }
        let bytes: Vec<Vec<u8>> = sent.iter().map(|s| as_bytes(s).to_vec()).collect();
        let got: Vec<Rec> = c
            .all_to_all(&bytes)
            .iter()
            .flat_map(|b| from_bytes::<Rec>(b))
            .collect();

        // the local nodes: the top, the units (stubs unless own or opened), own nodes, imports
        let mut recs: Vec<Rec> = top;
        recs.extend(units.iter().filter(|u| owner(u.g) != me));
        recs.extend(got);
        for u in &mine {
            let k = (u.node - d.node_lo) as usize;
            for (j, nd) in nodes[k..k + node_count(u.count as usize)]
                .iter()
                .enumerate()
            {
                recs.push(Rec::of(u.node + j as u32, nd, OPEN));
            }
        }
        // one record per node, an opened one before a stub
        recs.sort_unstable_by_key(|x| (x.g, x.kind));
        recs.dedup_by_key(|x| x.g);
        let index = |g: u32| {
            recs.binary_search_by_key(&g, |x| x.g)
                .expect("a child sent with its parent") as u32
        };
        let m = recs.len();
        let mut local = vec![Node::default(); m];
        let mut stub = vec![false; m];
        let mut partial = vec![false; m];
        let mut global = vec![0u32; m];
        let mut gidx = Vec::new();
        for (k, x) in recs.iter().enumerate() {
            global[k] = x.g;
            let mut nd = x.node();
            // a stub (an unopened remote node, internal or not), a leaf, or an internal node
            // (whose children, opened, were sent with it)
            if x.kind == STUB {
                stub[k] = true;
                nd.right = 0;
                nd.count = 0;
                nd.start = gidx.len() as u32;
            } else if nd.is_leaf() {
                nd.start = gidx.len() as u32;
                if x.sent == WHOLE {
                    gidx.extend(x.start as u64..(x.start + x.count) as u64);
                } else {
                    let kept = (0..x.count).filter(|j| x.sent >> j & 1 == 1);
                    gidx.extend(kept.map(|j| u64::from(x.start + j)));
                    nd.count = x.sent.count_ones();
                    partial[k] = nd.count < x.count;
                }
            } else {
                nd.right = index(x.right);
            }
            local[k] = nd;
        }
        // internal nodes' local particle runs, from their children
        for k in (0..m).rev() {
            if !local[k].is_leaf() {
                let (l, rr) = (local[k + 1], local[local[k].right as usize]);
                local[k].start = l.start;
                local[k].count = l.count + rr.count;
            }
        }
        let end = d.first + d.n_local as u64;
        let own = gidx.partition_point(|&g| g < d.first)..gidx.partition_point(|&g| g < end);
        let leaves = (0..m as u32)
            .filter(|&k| local[k as usize].is_leaf() && !stub[k as usize])
            .collect();
        Local {
            tree: Tree {
                nodes: local,
                leaves,
            },
            global,
            stub,
            partial,
            gidx,
            own,
            exports,
            fine_hmax,
        }
    }

    /// The local array of a per-particle quantity: the own values `own` (in the distributed
    /// build's order) with the imported ones around them. Collective.
    pub fn halo<C: Collective, T: Copy>(&self, c: &C, own: &[T]) -> Vec<T> {
        let send: Vec<Vec<u8>> = self
            .exports
            .iter()
            .map(|e| {
                let v: Vec<T> = e.iter().map(|&i| own[i as usize]).collect();
                as_bytes(&v).to_vec()
            })
            .collect();
        let got = c.all_to_all(&send);
        let mut out = Vec::with_capacity(self.gidx.len());
        for (q, b) in got.iter().enumerate() {
            if q == c.rank() {
                out.extend_from_slice(own);
            } else {
                out.extend(from_bytes::<T>(b));
            }
        }
        debug_assert_eq!(out.len(), self.gidx.len());
        out
    }

    /// To each rank the message `make` makes of the own particles it imports (their places
    /// among the own, ascending), and every rank's to this one. Collective.
    fn to_importers<C: Collective>(&self, c: &C, make: impl Fn(&[u32]) -> Vec<u8>) -> Vec<Vec<u8>> {
        let send: Vec<Vec<u8>> = self.exports.iter().map(|e| make(e)).collect();
        c.all_to_all(&send)
    }

    /// The halo's entries of several per-particle arrays (`arrays`: each the bytes of a local
    /// array, with its entries' size) from their owners, in place, in one exchange: each
    /// exported particle's entries of every array, one after the other. Collective; every rank
    /// passes the same arrays, in the same order.
    pub fn refresh<C: Collective>(&self, c: &C, arrays: &mut [(&mut [u8], usize)]) {
        let stride = stride(arrays);
        if stride == 0 {
            return;
        }
        let first = self.own.start;
        let got = self.to_importers(c, |e| {
            let mut b = Vec::with_capacity(e.len() * stride);
            for &i in e {
                put_entries(arrays, first + i as usize, &mut b);
            }
            b
        });
        // the local particles are every rank's, in rank order (the own among them)
        let mut at = 0;
        for (q, b) in got.iter().enumerate() {
            if q == c.rank() {
                at += self.own.len();
                continue;
            }
            for (j, entry) in b.chunks_exact(stride).enumerate() {
                take_entries(arrays, at + j, entry);
            }
            at += b.len() / stride;
        }
        debug_assert_eq!(at, self.gidx.len());
    }

    /// Where each rank's particles are among the local ones (the local particles are every
    /// rank's in rank order, each rank's in its export order): from every rank's global range.
    pub fn blocks(&self, ranges: &[Range<u64>]) -> Vec<Range<usize>> {
        let at = |g: u64| self.gidx.partition_point(|&x| x < g);
        ranges.iter().map(|r| at(r.start)..at(r.end)).collect()
    }

    /// [`Local::refresh`] of the halo entries whose owners' entries changed (`changed`, of a
    /// local index, asked of the own particles alone): each exported particle that changed
    /// goes as its place in the export list and its entries, so that a substep with few
    /// particles updated sends few. `blocks` from [`Local::blocks`]. Collective.
    pub fn refresh_some<C: Collective>(
        &self,
        c: &C,
        blocks: &[Range<usize>],
        arrays: &mut [(&mut [u8], usize)],
        changed: impl Fn(usize) -> bool,
    ) {
        let stride = stride(arrays);
        if stride == 0 {
            return;
        }
        let first = self.own.start;
        let got = self.to_importers(c, |e| {
            let places: Vec<u32> = (0..e.len() as u32)
                .filter(|&j| changed(first + e[j as usize] as usize))
                .collect();
            let mut b = Vec::with_capacity(4 + places.len() * (4 + stride));
            b.extend_from_slice(&(places.len() as u32).to_le_bytes());
            b.extend_from_slice(as_bytes(&places));
            for &j in &places {
                put_entries(arrays, first + e[j as usize] as usize, &mut b);
            }
            b
        });
        for (q, b) in got.iter().enumerate() {
            if q == c.rank() || b.len() < 4 {
                continue;
            }
            let m = u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize;
            let places: Vec<u32> = from_bytes(&b[4..4 + 4 * m]);
            let entries = &b[4 + 4 * m..];
            for (j, entry) in places.iter().zip(entries.chunks_exact(stride)) {
                take_entries(arrays, blocks[q].start + *j as usize, entry);
            }
        }
    }

    /// The other way from [`Local::refresh`]: each halo entry of `flags` to its owner, which
    /// keeps the largest of its own and every rank's (the limiter's wake flags, set by a
    /// rank's force pass on the neighbours it holds). The halo's entries are left as they
    /// were. Collective.
    pub fn reverse_max_u8<C: Collective>(&self, c: &C, blocks: &[Range<usize>], flags: &mut [u8]) {
        let me = c.rank();
        let send: Vec<Vec<u8>> = (0..blocks.len())
            .map(|q| {
                if q == me {
                    Vec::new()
                } else {
                    flags[blocks[q].clone()].to_vec()
                }
            })
            .collect();
        let got = c.all_to_all(&send);
        let first = self.own.start;
        for (q, b) in got.iter().enumerate() {
            if q == me {
                continue;
            }
            for (&i, &f) in self.exports[q].iter().zip(b) {
                let k = first + i as usize;
                flags[k] = flags[k].max(f);
            }
        }
    }

    /// Whether a walk of `tree` (this local tree, maybe refitted: its stubs as they were) for
    /// the box (centre `c`, half-widths `hw`) with `radius` (and
    /// `node_h_factor` h_max of each node, as [`crate::tree::candidates`]) comes within reach
    /// of a stub: the halo does not hold everything that search needs.
    #[allow(clippy::too_many_arguments)]
    pub fn reaches_stub(
        &self,
        tree: &Tree,
        dom: &Domain,
        c: &[f64; 3],
        hw: &[f64; 3],
        radius: f64,
        node_h_factor: f64,
        stack: &mut Vec<u32>,
    ) -> bool {
        self.reaches(tree, dom, (c, hw), (radius, node_h_factor), false, stack)
    }

    /// Whether a walk of `tree` (as [`Local::reaches_stub`]) for a search of radius `r` around
    /// the point `x` comes within reach of a stub or of a leaf imported in part: for a
    /// particle's search wider than the reach the halo was chosen for, which such a leaf may
    /// not hold.
    pub fn reaches_beyond_halo(&self, t: &Tree, x: &[f64; 3], r: f64, dom: &Domain) -> bool {
        self.reaches(t, dom, (x, &[0.0; 3]), (r, 0.0), true, &mut Vec::new())
    }

    fn reaches(
        &self,
        tree: &Tree,
        dom: &Domain,
        (c, hw): (&[f64; 3], &[f64; 3]),
        (radius, node_h_factor): (f64, f64),
        partial_too: bool,
        stack: &mut Vec<u32>,
    ) -> bool {
        let nodes = &tree.nodes;
        if nodes.is_empty() {
            return false;
        }
        stack.clear();
        stack.push(0);
        while let Some(k) = stack.pop() {
            let nd = &nodes[k as usize];
            let r = radius.max(node_h_factor * nd.hmax);
            if box_gap2(dom, c, hw, &nd.centre(), &nd.half()) >= r * r {
                continue;
            }
            if self.stub[k as usize] || partial_too && self.partial[k as usize] {
                return true;
            }
            if !nd.is_leaf() {
                stack.push(nd.right);
                stack.push(k + 1);
            }
        }
        false
    }
}

/// Of a search's candidates `cand` (indices into `pos`, `h`), the ones a pass keeps (as
/// [`crate::hydro::leaf::LeafCandidates`] does): live, and within `radius`, or `per_h` of
/// their own h, of the box (centre `c`, half-widths `hw`). A halo holds these, not whole leaves.
#[allow(clippy::too_many_arguments)]
pub fn kept(
    dom: &Domain,
    (pos, h): (&[V3], &[f64]),
    (c, hw): (&[f64; 3], &[f64; 3]),
    radius: f64,
    per_h: f64,
    cand: &[u32],
) -> Vec<u32> {
    let cv = V3::new(c[0], c[1], c[2]);
    cand.iter()
        .copied()
        .filter(|&b| {
            let (hb, d) = (h[b as usize], dom.sep(&pos[b as usize], &cv));
            let reach = radius.max(per_h * hb);
            hb > 0.0 && point_box_gap2(&[d[0], d[1], d[2]], hw) < reach * reach
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::comm::{as_bytes_mut, on_threads};
    use super::super::tree::dealt_round;
    use super::*;
    use crate::tree::candidates;

    /// On `r` thread-ranks: each own leaf's neighbour candidates from the local tree, in
    /// global indices, against the one-rank tree's, for searches `scale` × the reach the
    /// halo was built for; returns (leaves compared, leaves whose search reached a stub).
    fn compare(pos: &[V3], h: &[f64], dom: &Domain, r: usize, scale: f64) -> (usize, usize) {
        let (mut serial, order) = Tree::build(pos);
        let sp: Vec<V3> = order.iter().map(|&k| pos[k as usize]).collect();
        let sh: Vec<f64> = order.iter().map(|&k| h[k as usize]).collect();
        serial.refit(&sp, &sh);
        let radkern = 2.0;
        let out = on_threads(r, |c| {
            let (d, p, hh) = dealt_round(c, pos, h);
            let loc = Local::build(c, &d, &p, &hh, dom, radkern, 1.0);
            // the halo's positions are the one-rank run's
            let lp = loc.halo(c, &p);
            let lh = loc.halo(c, &hh);
            for (x, &gi) in lp.iter().zip(&loc.gidx) {
                assert_eq!(*x, sp[gi as usize]);
            }
            // and two arrays refreshed in place together: the same halo entries
            let (mut x, mut y) = (vec![V3::zeros(); lp.len()], vec![0.0; lp.len()]);
            x[loc.own.clone()].copy_from_slice(&p);
            y[loc.own.clone()].copy_from_slice(&hh);
            loc.refresh(c, &mut [as_bytes_mut(&mut x), as_bytes_mut(&mut y)]);
            assert_eq!(x, lp);
            assert_eq!(y, loc.halo(c, &hh));
            let (mut stack, mut got, mut want) = (Vec::new(), Vec::new(), Vec::new());
            let (mut compared, mut short) = (0, 0);
            for &k in &loc.tree.leaves {
                let nd = loc.tree.nodes[k as usize];
                if !loc.own.contains(&(nd.start as usize)) {
                    continue;
                }
                let sn = &serial.nodes[loc.global[k as usize] as usize];
                assert_eq!((nd.lo, nd.hi, nd.hmax), (sn.lo, sn.hi, sn.hmax));
                let radius = scale * radkern * nd.hmax;
                let (cc, hw) = (nd.centre(), nd.half());
                for f in [0.0, scale * radkern] {
                    // (beyond the reach it was chosen for, a leaf imported in part may lack
                    // what the search keeps)
                    let partial_too = scale > 1.0;
                    let (b, reach) = ((&cc, &hw), (radius, f));
                    if loc.reaches(&loc.tree, dom, b, reach, partial_too, &mut stack) {
                        short += 1;
                        continue;
                    }
                    // the candidates a pass keeps: the one-rank ones, in the same order
                    candidates(&loc.tree, dom, &cc, &hw, radius, f, &mut stack, &mut got);
                    candidates(&serial, dom, &cc, &hw, radius, f, &mut stack, &mut want);
                    let got = kept(dom, (&lp, &lh), b, radius, f, &got);
                    let want = kept(dom, (&sp, &sh), b, radius, f, &want);
                    let got_g: Vec<u32> =
                        got.iter().map(|&i| loc.gidx[i as usize] as u32).collect();
                    assert_eq!(
                        got_g,
                        want,
                        "rank {} of {r}: leaf {}",
                        c.rank(),
                        loc.global[k as usize]
                    );
                    compared += 1;
                }
            }
            (compared, short)
        });
        out.iter().fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
    }

    fn cloud(n: usize, seed: u64) -> (Vec<V3>, Vec<f64>) {
        let mut rng = crate::rng::XorShift(seed);
        let pos: Vec<V3> = (0..n)
            .map(|_| V3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()))
            .collect();
        // h about 1.2 interparticle spacings, varying fourfold
        let dx = (1.0 / n as f64).cbrt();
        let h = (0..n)
            .map(|_| 0.6 * dx * (1.0 + 3.0 * rng.next_f64()))
            .collect();
        (pos, h)
    }

    /// The sparse refresh moves the changed particles' entries alone to the halos that hold
    /// them, and the reverse exchange gives each owner the largest flag of every rank whose
    /// halo holds its particle (on 2 and 3 thread-ranks).
    #[test]
    fn sparse_refresh_and_flags_back_to_the_owners() {
        let (pos, h) = cloud(6_000, 0x2F_9A3C_11D4_7E05);
        let dom = Domain::open();
        for r in [2, 3] {
            on_threads(r, |c| {
                let (d, p, hh) = dealt_round(c, &pos, &h);
                let loc = Local::build(c, &d, &p, &hh, &dom, 2.0, 1.0);
                let mine = [(d.first, d.first + d.n_local as u64)];
                let ranges: Vec<Range<u64>> =
                    all_gather(c, &mine).iter().map(|&(a, b)| a..b).collect();
                let blocks = loc.blocks(&ranges);
                assert_eq!(blocks[c.rank()], loc.own);
                let n = loc.gidx.len();
                assert!(n > loc.own.len(), "a halo");
                // (the halo stale at 0; the particles of odd global index changed)
                let mut v = vec![0u64; n];
                for k in loc.own.clone() {
                    v[k] = loc.gidx[k] + 1;
                }
                let changed = |k: usize| loc.gidx[k] % 2 == 1;
                loc.refresh_some(c, &blocks, &mut [as_bytes_mut(&mut v)], changed);
                for (k, (&x, &g)) in v.iter().zip(&loc.gidx).enumerate() {
                    let held = loc.own.contains(&k) || g % 2 == 1;
                    assert_eq!(x, if held { g + 1 } else { 0 }, "particle {g}");
                }
                // each rank flags the halo particles of global index divisible by 3 with
                // its rank + 1
                let mut f = vec![0u8; n];
                for k in (0..n).filter(|k| !loc.own.contains(k) && loc.gidx[*k].is_multiple_of(3)) {
                    f[k] = c.rank() as u8 + 1;
                }
                loc.reverse_max_u8(c, &blocks, &mut f);
                let mut want = vec![0u8; loc.own.len()];
                for (q, e) in loc.exports.iter().enumerate() {
                    for &i in e {
                        if loc.gidx[loc.own.start + i as usize].is_multiple_of(3) {
                            want[i as usize] = want[i as usize].max(q as u8 + 1);
                        }
                    }
                }
                assert_eq!(&f[loc.own.clone()], &want[..]);
                assert!(want.iter().any(|&w| w > 0));
            });
        }
    }

    /// The bound the halo's drift check rests on (src/step/distributed.rs): every particle
    /// not imported lies at least R × grow × its fine node's h_max from each own particle,
    /// and that h_max is at least the particle's own h (2 and 3 thread-ranks, open and
    /// periodic).
    #[test]
    fn particles_not_imported_lie_beyond_the_fine_reach() {
        let (pos, h) = cloud(5_000, 0x7D_19E4_0B3A_55C2);
        let (_, order) = Tree::build(&pos);
        let sp: Vec<V3> = order.iter().map(|&k| pos[k as usize]).collect();
        let periodic = Domain {
            min: V3::zeros(),
            max: V3::new(1.0, 1.0, 1.0),
            periodic: [true; 3],
        };
        let (radkern, grow) = (2.0, 1.3);
        for dom in [&Domain::open(), &periodic] {
            for r in [2, 3] {
                let closest = on_threads(r, |c| {
                    let (d, p, hh) = dealt_round(c, &pos, &h);
                    let loc = Local::build(c, &d, &p, &hh, dom, radkern, grow);
                    assert_eq!(loc.fine_hmax.len(), p.len());
                    let mut held = vec![false; sp.len()];
                    for &g in &loc.gidx {
                        held[g as usize] = true;
                    }
                    let mut closest = f64::INFINITY;
                    for (k, x) in p.iter().enumerate() {
                        let reach = radkern * grow * loc.fine_hmax[k];
                        assert!(loc.fine_hmax[k] >= hh[k]);
                        for (b, y) in sp.iter().enumerate().filter(|(b, _)| !held[*b]) {
                            let dist = dom.sep(x, y).norm();
                            assert!(dist >= reach, "rank {}: {k} and {b}", c.rank());
                            closest = closest.min(dist / reach);
                        }
                    }
                    closest
                });
                // (and the bound is not idle: some pair comes near it; in the periodic box
                // on 2 ranks all is imported)
                let nearest = closest.iter().fold(f64::INFINITY, |m: f64, &x| m.min(x));
                if !dom.any_periodic() {
                    assert!(nearest < 1.5, "{r} ranks: {nearest}");
                }
            }
        }
    }

    #[test]
    fn own_leaves_find_the_one_rank_candidates_in_the_halo() {
        let (pos, h) = cloud(12_000, 0x51_7CC1_B727_220A);
        let open = Domain::open();
        let periodic = Domain {
            min: V3::zeros(),
            max: V3::new(1.0, 1.0, 1.0),
            periodic: [true; 3],
        };
        for dom in [&open, &periodic] {
            for r in [1, 2, 3, 5] {
                // the reach the halo was built for: never short
                let (compared, short) = compare(&pos, &h, dom, r, 1.0);
                assert_eq!(short, 0, "{r} ranks");
                assert!(compared > 0);
                // h grown far past it: the searches that would miss particles say so, and
                // those that do not find the one-rank candidates (in the periodic box a few
                // domains are within reach of each other everywhere: all is imported there)
                let (_, short) = compare(&pos, &h, dom, r, 10.0);
                if r == 1 {
                    assert_eq!(short, 0);
                } else if !dom.any_periodic() {
                    assert!(short > 0, "{r} ranks at 10 × h: none short");
                }
            }
        }
    }
}
