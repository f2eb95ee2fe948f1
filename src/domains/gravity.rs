//! The gravity walk across domains (issue 18, item 4): each rank's locally essential tree,
//! built for each evaluation at the positions it is evaluated at.
//!
//! A rank's targets are its own particles. The one-rank walk (`gravity::fmm`) pairs a target
//! node A with a source node B and takes B's expansion (far), sums B's particles (two near
//! leaves) or opens one of the two; the nodes a rank's targets pass through are its own and
//! the tree's top (the nodes spanning several ranks). So a rank can replay the one-rank walk
//! for its targets exactly, with nothing but the one-rank decisions, provided it holds every
//! source node the walk visits (moments), the children of every source it opens and the
//! particles of every source leaf it sums. Those it gets **on demand**:
//! - every rank's units' moments (one all-gather), from which every rank combines the top's;
//! - then rounds of a *dry walk* — the walk's decisions alone, for pairs whose source is not
//!   one of the rank's own subtrees (those it holds whole) — that stop where a source of
//!   another rank must be opened (its children's moments are asked for) or summed (its
//!   particles, unless the hydro halo holds them already); one exchange of requests and one
//!   of replies a round, until no rank asks for anything (about one round a tree level below
//!   the units).
//!
//! The walk then runs on the tree so gathered (the nodes in the global order, so that every
//! tie between equal nodes breaks as on one rank, and unopened remote nodes as empty stubs it
//! never opens), with the order of each node's sums chosen from the whole tree's counts
//! ([`crate::gravity::fmm::Whole`]): every own particle's field is the one-rank field, bit for
//! bit.

use super::comm::{Collective, all_gather, as_bytes, from_bytes};
use super::local::Local;
use super::tree::Distributed;
use crate::gravity::fmm::{Only, Whole, gravity_of};
use crate::gravity::moments::{Moments, combine_at};
use crate::gravity::walk::{Reach, Visit, decide_on};
use crate::particles::{Particles, V3};
use crate::tree::{ActiveSet, Node, Tree};
use std::collections::HashMap;
use std::ops::Range;

/// A node sent between ranks: its global index, its right child's (0 for a leaf), its
/// particles in the whole tree, its moments (plain data, no padding).
#[repr(C)]
#[derive(Clone, Copy, Default)]
struct NodeRec {
    g: u32,
    right: u32,
    count: u32,
    _pad: u32,
    mom: Moments,
}

/// A particle sent for the near field: what the walk's direct sums read.
#[repr(C)]
#[derive(Clone, Copy, Default)]
struct PartRec {
    pos: [f64; 3],
    h: f64,
    itype: u32,
    _pad: u32,
}

/// A request for a leaf's particles (else for an internal node's children).
const LEAF: u32 = 1 << 31;

/// At most this many rounds (a tree is never deeper).
const MAX_ROUNDS: u32 = 64;

/// Where a remote leaf's particles are.
#[derive(Clone, Copy)]
enum Parts {
    None,
    /// In the hydro halo: from this local particle.
    Halo(u32),
    /// Received: from this entry of the received particles.
    Got(u32),
}

/// A node as the walk refers to it: an own node (its index in the local tree) or a known one
/// (its entry in the list of the top's and the other ranks' nodes this rank knows): no
/// lookup by global index in the walk.
#[derive(Clone, Copy, PartialEq, Debug)]
struct Ref(u32);

const KNOWN: u32 = 1 << 31;

impl Ref {
    fn own(k: usize) -> Ref {
        Ref(k as u32)
    }
    fn known(i: usize) -> Ref {
        Ref(i as u32 | KNOWN)
    }
    fn is_own(self) -> bool {
        self.0 & KNOWN == 0
    }
    fn index(self) -> usize {
        (self.0 & !KNOWN) as usize
    }
}

/// A node of the top or of another rank, as this rank knows it.
#[derive(Clone, Copy)]
struct Known {
    /// Its global index, its right child's (0: a leaf), its particles in the whole tree.
    g: u32,
    right: u32,
    count: u32,
    mom: Moments,
    /// Its children, once held.
    kids: [Ref; 2],
    /// Its children (internal) or particles (leaf) are held.
    opened: bool,
    requested: bool,
    /// The dry walk opened it or summed its particles (its request is worth making again).
    used: bool,
    /// A node of the top over some own particles: a target of this rank's walk.
    wanted: bool,
    parts: Parts,
}

impl Known {
    fn of(r: &NodeRec) -> Known {
        Known {
            g: r.g,
            right: r.right,
            count: r.count,
            mom: r.mom,
            kids: [Ref(0); 2],
            opened: false,
            requested: false,
            used: false,
            wanted: false,
            parts: Parts::None,
        }
    }
}

/// What a rank's walk needs, as gathered: the tree, its moments and particles.
pub struct Essential {
    pub tree: Tree,
    pub mom: Vec<Moments>,
    /// Each node's particles in the whole tree.
    pub count: Vec<u32>,
    /// The own particles and the other ranks' the near field sums (position, h, type).
    pub parts: Particles,
    /// Where the own particles are among them (in the order of the local ones).
    pub own: Range<usize>,
    /// The own particles, as the walk's targets (all, or those of a substep).
    pub active: ActiveSet,
    /// The targets are a substep's active particles, not all the own.
    sparse: bool,
    /// Exchange rounds taken, nodes and particles received.
    pub rounds: u32,
    pub nodes_in: u64,
    pub particles_in: u64,
    /// Per rank: the requests made of it that the walk used, in the order made — a hint
    /// for the next evaluation of the same targets ([`essential`]'s `hint`).
    pub asked: Vec<Vec<u32>>,
}

impl Essential {
    /// The field at the own particles (opening angle `theta`, constant `g`; `n_whole`
    /// particles in the whole tree) into `acc` and `pot`, at the own particles' places
    /// `own` among the local ones.
    pub fn field(
        &self,
        theta: f64,
        g: f64,
        n_whole: usize,
        acc: &mut [V3],
        pot: &mut [f64],
        own: Range<usize>,
    ) {
        let n = self.parts.len();
        let (mut a, mut ph) = (vec![V3::zeros(); n], vec![0.0; n]);
        let only = Only {
            active: &self.active,
            mom: &self.mom,
        };
        let whole = Whole {
            n: n_whole,
            count: &self.count,
        };
        gravity_of(
            &self.parts,
            &self.tree,
            theta,
            g,
            &mut a,
            &mut ph,
            only,
            Some(whole),
        );
        if self.sparse {
            // (the others keep theirs, as on one rank)
            for &j in &self.active.list {
                let (j, k) = (j as usize, own.start + j as usize - self.own.start);
                (acc[k], pot[k]) = (a[j], ph[j]);
            }
        } else {
            acc[own.clone()].copy_from_slice(&a[self.own.clone()]);
            pot[own].copy_from_slice(&ph[self.own.clone()]);
        }
    }
}

/// The rank's own nodes: global `lo .. lo + n`, local `base ..`.
struct OwnNodes {
    lo: u32,
    n: u32,
    base: usize,
}

impl OwnNodes {
    fn local(&self, g: u32) -> Option<usize> {
        (g >= self.lo && g < self.lo + self.n).then(|| self.base + (g - self.lo) as usize)
    }
}

/// The rank that owns global node `g` below the top: its unit's.
fn owner(d: &Distributed, g: u32) -> usize {
    let k = d.units.partition_point(|u| u.node <= g);
    d.units[k - 1].owner as usize
}

/// Build this rank's locally essential tree (collective). `d` the distributed build,
/// `local` the rank's local view of it and `lt` its local tree (`local.tree`, or the tree a
/// run holds in its place), `p` the local particles (own and halo), `mom` the moments over
/// `lt` (those of the own subtrees are used), `theta` the walk's opening angle. `targets`
/// (over `lt`: own particles alone), where the walk is for a substep's active particles:
/// the dry walk then follows only the target nodes holding one, as the one-rank walk does.
/// `hint` (every rank passing one, or none): per rank, requests to make of it at once
/// before the dry walk — an earlier evaluation's [`Essential::asked`] over the same tree —
/// so that the walk finds most of what it needs in one exchange instead of a round a
/// level. What was asked and not needed changes nothing but the bytes sent.
pub fn essential<C: Collective>(
    c: &C,
    (d, local, lt): (&Distributed, &Local, &Tree),
    p: &Particles,
    mom: &[Moments],
    theta: f64,
    targets: Option<&ActiveSet>,
    hint: Option<&[Vec<u32>]>,
) -> Essential {
    let me = c.rank();
    let theta2 = theta * theta;
    let own = OwnNodes {
        lo: d.node_lo,
        n: d.nodes.len() as u32,
        base: if d.nodes.is_empty() {
            0
        } else {
            local
                .global
                .binary_search(&d.node_lo)
                .expect("the own nodes in the local tree")
        },
    };
    // every rank's units' moments
    let mine: Vec<NodeRec> = d
        .units
        .iter()
        .filter(|u| u.owner as usize == me)
        .map(|u| {
            let k = own.local(u.node).expect("an own unit");
            let nd = &d.nodes[(u.node - d.node_lo) as usize];
            NodeRec {
                g: u.node,
                right: nd.right,
                count: nd.count,
                _pad: 0,
                mom: mom[k],
            }
        })
        .collect();
    let units: Vec<NodeRec> = all_gather(c, &mine);
    // the known nodes: the other ranks' units, then the top (own units are own nodes)
    let mut known: Vec<Known> = units
        .iter()
        .filter(|u| owner(d, u.g) != me)
        .map(Known::of)
        .collect();
    let n_units = known.len();
    for (g, nd) in &d.top {
        known.push(Known::of(&NodeRec {
            g: *g,
            right: nd.right,
            count: nd.count,
            ..Default::default()
        }));
    }
    let mut at: HashMap<u32, usize> = known.iter().enumerate().map(|(i, k)| (k.g, i)).collect();
    let resolve = |g: u32| match at.get(&g) {
        Some(&i) => Ref::known(i),
        None => Ref::own(
            own.local(g)
                .expect("a node of the top, a unit or an own node"),
        ),
    };
    let (first, end) = (d.first, d.first + d.n_local as u64);
    // the top's moments from its children, children first (the top is in tree order)
    for (j, (g, nd)) in d.top.iter().enumerate().rev() {
        let kids = [resolve(g + 1), resolve(nd.right)];
        let [l, r] = kids.map(|k| {
            if k.is_own() {
                mom[k.index()]
            } else {
                known[k.index()].mom
            }
        });
        let centre = local
            .global
            .binary_search(g)
            .map_or(nd.centre(), |k| lt.nodes[k].centre());
        let s = nd.start as u64;
        let k = &mut known[n_units + j];
        k.mom = combine_at(centre, &l, &r);
        k.kids = kids;
        k.opened = true;
        k.wanted = d.n_local > 0 && s < end && s + nd.count as u64 > first;
        if let Some(t) = targets {
            // (a top node holds an own target: its place in the local tree is flagged)
            k.wanted &= local.global.binary_search(g).is_ok_and(|l| t.node_has(l));
        }
    }
    // a node's global index, moments, whether a leaf, and children
    fn node<'a>(
        (lt, global, mom): (&Tree, &[u32], &'a [Moments]),
        known: &'a [Known],
        r: Ref,
    ) -> (u32, &'a Moments, bool, [Ref; 2]) {
        if r.is_own() {
            let k = r.index();
            let nd = &lt.nodes[k];
            let kids = [Ref::own(k + 1), Ref::own(nd.right as usize)];
            (global[k], &mom[k], nd.is_leaf(), kids)
        } else {
            let kn = &known[r.index()];
            (kn.g, &kn.mom, kn.right == 0, kn.kids)
        }
    }
    let held = (lt, &local.global[..], mom);

    // the dry walk, round by round
    let nr = c.size();
    let root = if d.n_total == 0 {
        None
    } else {
        Some(resolve(0))
    };
    let mut stack: Vec<(Ref, Ref)> = root.map(|r| (r, r)).into_iter().collect();
    let mut got_parts: Vec<PartRec> = Vec::new();
    let (mut rounds, mut nodes_in) = (0u32, 0u64);
    // every request made, per rank, with the known node it was for
    let mut made: Vec<Vec<(u32, usize)>> = vec![Vec::new(); nr];
    // a reply's entry for request `x` of the known node `i`, from `bytes` at `*at_b`
    let mut take = |known: &mut Vec<Known>,
                    at: &mut HashMap<u32, usize>,
                    x: u32,
                    i: usize,
                    bytes: &[u8],
                    at_b: &mut usize| {
        if x & LEAF != 0 {
            let n = known[i].count as usize;
            let sz = std::mem::size_of::<PartRec>();
            let parts = from_bytes::<PartRec>(&bytes[*at_b..*at_b + n * sz]);
            *at_b += n * sz;
            known[i].parts = Parts::Got(got_parts.len() as u32);
            got_parts.extend(parts);
        } else {
            let sz = std::mem::size_of::<NodeRec>();
            let kids = from_bytes::<NodeRec>(&bytes[*at_b..*at_b + 2 * sz]);
            *at_b += 2 * sz;
            known[i].kids = [Ref::known(known.len()), Ref::known(known.len() + 1)];
            for kid in &kids {
                at.insert(kid.g, known.len());
                known.push(Known::of(kid));
            }
            nodes_in += 2;
        }
        known[i].opened = true;
    };
    if let Some(hint) = hint {
        // (in the order first made: a node's parent was opened before it was asked for)
        let none = Vec::new();
        let ask: Vec<&Vec<u32>> = (0..nr).map(|q| hint.get(q).unwrap_or(&none)).collect();
        let got = exchange(c, (d, lt, &own, p, mom), &ask);
        for (q, bytes) in got.iter().enumerate() {
            let mut at_b = 0;
            for &x in ask[q] {
                let i = at[&(x & !LEAF)];
                known[i].requested = true;
                made[q].push((x, i));
                take(&mut known, &mut at, x, i, bytes, &mut at_b);
            }
            debug_assert_eq!(at_b, bytes.len());
        }
    }
    loop {
        let mut req: Vec<Vec<u32>> = vec![Vec::new(); nr];
        let mut req_at: Vec<Vec<usize>> = vec![Vec::new(); nr];
        let mut parked = Vec::new();
        while let Some((a, b)) = stack.pop() {
            // (an own source subtree is held whole: nothing below it to ask for)
            if b.is_own() || !a.is_own() && !known[a.index()].wanted {
                continue;
            }
            // (an own target subtree without a target this substep)
            if a.is_own() && targets.is_some_and(|t| !t.node_has(a.index())) {
                continue;
            }
            let (ga, ma, la, ka) = node(held, &known, a);
            let (gb, mb, lb, kb) = node(held, &known, b);
            let visit = decide_on(theta2, (ga, &Reach::of(ma), la), (gb, &Reach::of(mb), lb));
            let (opened, requested) = (known[b.index()].opened, known[b.index()].requested);
            if matches!(visit, Visit::Near | Visit::SplitB) {
                known[b.index()].used = true;
            }
            match visit {
                Visit::Skip | Visit::Far => {}
                Visit::Near | Visit::SplitB if !opened => {
                    let i = b.index();
                    let in_halo = local.global.binary_search(&gb).ok();
                    // (a leaf of the hydro halo imported whole: its particles are here)
                    let whole = |k: usize| lb && !local.stub[k] && !local.partial[k];
                    if let Some(k) = in_halo.filter(|&k| whole(k)) {
                        known[i].opened = true;
                        known[i].parts = Parts::Halo(lt.nodes[k].start);
                        continue;
                    }
                    if !requested {
                        known[i].requested = true;
                        let q = owner(d, gb);
                        let x = if lb { gb | LEAF } else { gb };
                        req[q].push(x);
                        req_at[q].push(i);
                        made[q].push((x, i));
                    }
                    parked.push((a, b));
                }
                Visit::Near => {}
                Visit::SplitB => {
                    stack.push((a, kb[1]));
                    stack.push((a, kb[0]));
                }
                Visit::SplitA => {
                    stack.push((ka[1], b));
                    stack.push((ka[0], b));
                }
                Visit::SplitSelf => {
                    let [c1, c2] = ka;
                    stack.extend([(c2, c1), (c2, c2), (c1, c2), (c1, c1)]);
                }
            }
        }
        let mut asked = [req.iter().map(|q| q.len() as u64).sum::<u64>()];
        c.sum_u64(&mut asked);
        if asked[0] == 0 {
            break;
        }
        rounds += 1;
        assert!(
            rounds <= MAX_ROUNDS,
            "the essential tree's walk did not end"
        );
        // the requests, and the replies to them: an internal node's two children, a leaf's
        // particles, in the order asked
        let got = exchange(c, (d, lt, &own, p, mom), &req);
        for (q, bytes) in got.iter().enumerate() {
            let mut at_b = 0;
            for (&x, &i) in req[q].iter().zip(&req_at[q]) {
                take(&mut known, &mut at, x, i, bytes, &mut at_b);
            }
            debug_assert_eq!(at_b, bytes.len());
        }
        stack = parked;
    }
    let asked = made
        .iter()
        .map(|m| {
            m.iter()
                .filter(|&&(_, i)| known[i].used)
                .map(|&(x, _)| x)
                .collect()
        })
        .collect();
    assemble(
        (d, local, lt),
        p,
        mom,
        &own,
        &known,
        &got_parts,
        (rounds, nodes_in),
        targets,
        asked,
    )
}

/// Requests `req` (per rank) sent, every rank's requests of this one answered, and the
/// answers to this one's returned, per rank (collective).
fn exchange<C: Collective, Q: AsRef<[u32]>>(
    c: &C,
    (d, lt, own, p, mom): (&Distributed, &Tree, &OwnNodes, &Particles, &[Moments]),
    req: &[Q],
) -> Vec<Vec<u8>> {
    let send: Vec<Vec<u8>> = req.iter().map(|q| as_bytes(q.as_ref()).to_vec()).collect();
    let asks = c.all_to_all(&send);
    let replies: Vec<Vec<u8>> = asks
        .iter()
        .map(|b| reply(d, lt, own, p, mom, &from_bytes::<u32>(b)))
        .collect();
    c.all_to_all(&replies)
}

/// The reply to another rank's requests `asks` (global node indices of this rank's subtrees;
/// [`LEAF`] set for a leaf's particles).
fn reply(
    d: &Distributed,
    lt: &Tree,
    own: &OwnNodes,
    p: &Particles,
    mom: &[Moments],
    asks: &[u32],
) -> Vec<u8> {
    let mut out = Vec::new();
    for &x in asks {
        let g = x & !LEAF;
        let k = own.local(g).expect("a request for an own node");
        if x & LEAF != 0 {
            let nd = &lt.nodes[k];
            let v: Vec<PartRec> = (nd.start as usize..(nd.start + nd.count) as usize)
                .map(|i| PartRec {
                    pos: [p.pos[i][0], p.pos[i][1], p.pos[i][2]],
                    h: p.h[i],
                    itype: u32::from(p.itype[i]),
                    _pad: 0,
                })
                .collect();
            out.extend_from_slice(as_bytes(&v));
        } else {
            let nd = &d.nodes[(g - d.node_lo) as usize];
            let kids: Vec<NodeRec> = [g + 1, nd.right]
                .iter()
                .map(|&cg| {
                    let cn = &d.nodes[(cg - d.node_lo) as usize];
                    NodeRec {
                        g: cg,
                        right: cn.right,
                        count: cn.count,
                        _pad: 0,
                        mom: mom[own.local(cg).expect("an own node")],
                    }
                })
                .collect();
            out.extend_from_slice(as_bytes(&kids));
        }
    }
    out
}

/// The essential tree from the own nodes and those known: every node in the global order,
/// the leaves' particles after one another.
#[allow(clippy::too_many_arguments)]
fn assemble(
    (d, local, lt): (&Distributed, &Local, &Tree),
    p: &Particles,
    mom: &[Moments],
    own: &OwnNodes,
    known: &[Known],
    got: &[PartRec],
    (rounds, nodes_in): (u32, u64),
    targets: Option<&ActiveSet>,
    asked: Vec<Vec<u32>>,
) -> Essential {
    // every node, by global index: the known ones, and the own ones that are not of the top
    let mut top_here = vec![false; own.n as usize];
    for k in known {
        if let Some(j) = k.g.checked_sub(own.lo).filter(|&j| j < own.n) {
            top_here[j as usize] = true;
        }
    }
    let mut gs: Vec<(u32, Ref)> = known
        .iter()
        .enumerate()
        .map(|(i, k)| (k.g, Ref::known(i)))
        .collect();
    gs.extend(
        (0..own.n)
            .filter(|&j| !top_here[j as usize])
            .map(|j| (own.lo + j, Ref::own(own.base + j as usize))),
    );
    gs.sort_unstable_by_key(|x| x.0);
    let m = gs.len();
    let index = |g: u32| {
        gs.binary_search_by_key(&g, |x| x.0)
            .expect("a child of a held node") as u32
    };
    let mut nodes = vec![Node::default(); m];
    let mut emom = vec![Moments::default(); m];
    let mut count = vec![0u32; m];
    let mut leaves = Vec::new();
    let mut ep = Particles {
        massoftype: p.massoftype,
        ..Default::default()
    };
    let mut own_start = None;
    let push_local = |ep: &mut Particles, from: usize, n: usize| {
        ep.pos.extend_from_slice(&p.pos[from..from + n]);
        ep.h.extend_from_slice(&p.h[from..from + n]);
        ep.itype.extend_from_slice(&p.itype[from..from + n]);
    };
    for (e, &(g, r)) in gs.iter().enumerate() {
        let nd = &mut nodes[e];
        let start = ep.pos.len() as u32;
        nd.start = start;
        if r.is_own() {
            let l = r.index();
            let ln = &lt.nodes[l];
            emom[e] = mom[l];
            count[e] = ln.count;
            (nd.lo, nd.hi, nd.hmax) = (ln.lo, ln.hi, ln.hmax);
            if ln.is_leaf() {
                own_start.get_or_insert(start as usize);
                push_local(&mut ep, ln.start as usize, ln.count as usize);
                nd.count = ln.count;
                leaves.push(e as u32);
            } else {
                nd.right = index(d.nodes[(g - d.node_lo) as usize].right);
            }
            continue;
        }
        let k = &known[r.index()];
        emom[e] = k.mom;
        count[e] = k.count;
        if let Ok(l) = local.global.binary_search(&g) {
            (nd.lo, nd.hi, nd.hmax) = (lt.nodes[l].lo, lt.nodes[l].hi, lt.nodes[l].hmax);
        }
        if k.right != 0 {
            // (an unopened internal node stays a stub: the walk never opens it)
            if k.opened {
                nd.right = index(k.right);
            }
            continue;
        }
        let n = k.count as usize;
        match k.parts {
            Parts::None => continue,
            Parts::Halo(i) => push_local(&mut ep, i as usize, n),
            Parts::Got(j) => {
                for x in &got[j as usize..j as usize + n] {
                    ep.pos.push(V3::new(x.pos[0], x.pos[1], x.pos[2]));
                    ep.h.push(x.h);
                    ep.itype.push(x.itype as u8);
                }
            }
        }
        nd.count = k.count;
        leaves.push(e as u32);
    }
    // internal nodes' particle runs, from their children
    for k in (0..m).rev() {
        if !nodes[k].is_leaf() {
            let (l, r) = (nodes[k + 1], nodes[nodes[k].right as usize]);
            nodes[k].start = l.start;
            nodes[k].count = l.count + r.count;
        }
    }
    let first = own_start.unwrap_or(0);
    let own_range = first..first + d.n_local;
    let tree = Tree { nodes, leaves };
    let mut active = ActiveSet {
        mask: vec![false; ep.pos.len()],
        ..Default::default()
    };
    match targets {
        // (the own particles are the local ones' own run, in order)
        Some(t) => active.mask[own_range.clone()].copy_from_slice(&t.mask[local.own.clone()]),
        None => active.mask[own_range.clone()].fill(true),
    }
    active.mark_nodes(&tree);
    Essential {
        tree,
        mom: emom,
        count,
        particles_in: got.len() as u64,
        parts: ep,
        own: own_range,
        active,
        sparse: targets.is_some(),
        rounds,
        nodes_in,
        asked,
    }
}

#[cfg(test)]
mod tests {
    use super::super::comm::on_threads;
    use super::super::tree::dealt_round;
    use super::*;
    use crate::boundary::Domain;
    use crate::gravity::fmm::gravity;
    use crate::gravity::moments;

    /// A clumpy cloud: a third of the points in a tight clump, the rest spread (so the tree's
    /// sizes vary, and the walk opens remote nodes to many depths).
    fn cloud(n: usize, seed: u64) -> (Vec<V3>, Vec<f64>) {
        let mut rng = crate::rng::XorShift(seed);
        let pos: Vec<V3> = (0..n)
            .map(|i| {
                let s = if i % 3 == 0 { 0.1 } else { 1.0 };
                V3::new(
                    0.3 + s * rng.next_f64(),
                    0.2 + s * rng.next_f64(),
                    0.4 + s * rng.next_f64(),
                )
            })
            .collect();
        let dx = (1.0 / n as f64).cbrt();
        let h = (0..n).map(|_| 0.6 * dx * (1.0 + rng.next_f64())).collect();
        (pos, h)
    }

    /// A rank's local particles (own and halo) of `n` of unit total mass, as gas.
    fn local_gas<C: Collective>(c: &C, loc: &Local, p: &[V3], h: &[f64], n: usize) -> Particles {
        let mut lp = Particles {
            pos: loc.halo(c, p),
            h: loc.halo(c, h),
            ..Default::default()
        };
        lp.itype = vec![1; lp.pos.len()];
        lp.massoftype[0] = 1.0 / n as f64;
        lp
    }

    /// The walk over an essential tree (of `n` particles in the whole tree): every entry's
    /// acceleration and potential (the targets' set).
    fn walk(e: &Essential, n: usize, theta: f64) -> (Vec<V3>, Vec<f64>) {
        let ne = e.parts.len();
        let (mut a, mut ph) = (vec![V3::zeros(); ne], vec![0.0; ne]);
        let only = Only {
            active: &e.active,
            mom: &e.mom,
        };
        let w = Whole { n, count: &e.count };
        gravity_of(
            &e.parts,
            &e.tree,
            theta,
            1.0,
            &mut a,
            &mut ph,
            only,
            Some(w),
        );
        (a, ph)
    }

    #[test]
    fn every_own_particle_gets_the_one_rank_field_bit_for_bit() {
        let n = 9_000;
        let (pos, h) = cloud(n, 0x9E37_79B9_7F4A_7C15);
        let theta = 0.5;
        // the one-rank field, in the one-rank tree's order
        let (mut serial, order) = Tree::build(&pos);
        let sp: Vec<V3> = order.iter().map(|&k| pos[k as usize]).collect();
        let sh: Vec<f64> = order.iter().map(|&k| h[k as usize]).collect();
        serial.refit(&sp, &sh);
        let mut whole = Particles {
            pos: sp.clone(),
            h: sh.clone(),
            itype: vec![1; n],
            ..Default::default()
        };
        whole.massoftype[0] = 1.0 / n as f64;
        let (mut acc, mut pot) = (Vec::new(), Vec::new());
        gravity(&whole, &serial, theta, 1.0, &mut acc, &mut pot);
        let dom = Domain::open();
        for r in [1, 2, 3, 5] {
            let out = on_threads(r, |c| {
                let (d, p, hh) = dealt_round(c, &pos, &h);
                let loc = Local::build(c, &d, &p, &hh, &dom, 2.0, 1.0);
                let lp = local_gas(c, &loc, &p, &hh, n);
                let mom = moments::build(&loc.tree, &lp);
                let e = essential(c, (&d, &loc, &loc.tree), &lp, &mom, theta, None, None);
                let (a, ph) = walk(&e, n, theta);
                let own: Vec<(u64, V3, f64)> = e
                    .own
                    .clone()
                    .zip(loc.own.clone())
                    .map(|(i, k)| (loc.gidx[k], a[i], ph[i]))
                    .collect();
                (own, e.rounds, e.particles_in)
            });
            let mut seen = 0;
            for (own, rounds, got) in &out {
                for &(gi, a, ph) in own {
                    let gi = gi as usize;
                    assert_eq!(a, acc[gi], "{r} ranks: particle {gi}");
                    assert_eq!(ph.to_bits(), pot[gi].to_bits(), "{r} ranks: Φ of {gi}");
                    seen += 1;
                }
                if r == 1 {
                    assert_eq!((*rounds, *got), (0, 0));
                } else {
                    assert!(*rounds > 0);
                }
            }
            assert_eq!(seen, n, "{r} ranks");
        }
    }

    /// A hint (the requests an earlier evaluation used) changes nothing but the exchanges:
    /// for a few targets, the walk with the hint of the same targets asks nothing more, and
    /// with that of every own particle (more than needed) the field is the same, bit for bit,
    /// as without one (2 and 3 thread-ranks).
    #[test]
    fn a_hint_saves_rounds_and_changes_no_bit() {
        let n = 6_000;
        let (pos, h) = cloud(n, 0x2545_F491_4F6C_DD1D);
        let theta = 0.5;
        let dom = Domain::open();
        for r in [2, 3] {
            on_threads(r, |c| {
                let (d, p, hh) = dealt_round(c, &pos, &h);
                let loc = Local::build(c, &d, &p, &hh, &dom, 2.0, 1.0);
                let lp = local_gas(c, &loc, &p, &hh, n);
                let mom = moments::build(&loc.tree, &lp);
                // (every 13th own particle a target)
                let mut few = ActiveSet {
                    mask: vec![false; lp.pos.len()],
                    ..Default::default()
                };
                for k in loc.own.clone().step_by(13) {
                    few.mask[k] = true;
                }
                few.mark_nodes(&loc.tree);
                let field = |e: &Essential| {
                    let (a, ph) = walk(e, n, theta);
                    e.active
                        .list
                        .iter()
                        .map(|&i| (a[i as usize], ph[i as usize].to_bits()))
                        .collect::<Vec<_>>()
                };
                let tree = (&d, &loc, &loc.tree);
                let all = essential(c, tree, &lp, &mom, theta, None, None);
                let plain = essential(c, tree, &lp, &mom, theta, Some(&few), None);
                let again = essential(c, tree, &lp, &mom, theta, Some(&few), Some(&plain.asked));
                let more = essential(c, tree, &lp, &mom, theta, Some(&few), Some(&all.asked));
                assert!(plain.rounds > 0);
                assert_eq!(
                    again.rounds,
                    0,
                    "rank {}: the same targets' hint asked more",
                    c.rank()
                );
                assert_eq!(more.rounds, 0);
                let want = field(&plain);
                assert!(!want.is_empty());
                assert_eq!(field(&again), want);
                assert_eq!(field(&more), want);
                // (what the hint asked and the walk used is what it asked again)
                assert_eq!(again.asked, plain.asked);
            });
        }
    }
}
