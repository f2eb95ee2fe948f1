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
//! never opens), with the hand-off between its serial top and its tasks chosen from the whole
//! tree's counts ([`crate::gravity::fmm::Whole`]): every own particle's field is the one-rank
//! field, bit for bit.

use super::comm::{Collective, all_gather, as_bytes, from_bytes};
use super::local::Local;
use super::tree::Distributed;
use crate::gravity::fmm::{Only, Visit, Whole, decide_on, gravity_of_part};
use crate::gravity::moments::{Moments, combine_at};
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

/// A node of the top or of another rank, as this rank knows it.
#[derive(Clone, Copy)]
struct Known {
    right: u32,
    count: u32,
    mom: Moments,
    /// Its children (internal) or particles (leaf) are held.
    opened: bool,
    requested: bool,
    parts: Parts,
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
    /// The own particles, as the walk's targets.
    pub active: ActiveSet,
    /// Exchange rounds taken, nodes and particles received.
    pub rounds: u32,
    pub nodes_in: u64,
    pub particles_in: u64,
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
        gravity_of_part(
            &self.parts,
            &self.tree,
            theta,
            g,
            &mut a,
            &mut ph,
            only,
            whole,
        );
        acc[own.clone()].copy_from_slice(&a[self.own.clone()]);
        pot[own].copy_from_slice(&ph[self.own.clone()]);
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
/// `lt` (those of the own subtrees are used), `theta` the walk's opening angle.
pub fn essential<C: Collective>(
    c: &C,
    (d, local, lt): (&Distributed, &Local, &Tree),
    p: &Particles,
    mom: &[Moments],
    theta: f64,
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
    let local_of = |g: u32| local.global.binary_search(&g).ok();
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
    let mut known: HashMap<u32, Known> = HashMap::with_capacity(4 * units.len());
    let unknown = |r: &NodeRec| Known {
        right: r.right,
        count: r.count,
        mom: r.mom,
        opened: false,
        requested: false,
        parts: Parts::None,
    };
    for u in &units {
        // (own units are walked as own nodes)
        if owner(d, u.g) != me {
            known.insert(u.g, unknown(u));
        }
    }
    // the top's moments from its children, children first
    let child_mom = |known: &HashMap<u32, Known>, g: u32| match known.get(&g) {
        Some(k) => k.mom,
        None => mom[own.local(g).expect("an own unit under the top")],
    };
    for (g, nd) in d.top.iter().rev() {
        let centre = local_of(*g).map_or(nd.centre(), |k| lt.nodes[k].centre());
        let m = combine_at(
            centre,
            &child_mom(&known, g + 1),
            &child_mom(&known, nd.right),
        );
        known.insert(
            *g,
            Known {
                right: nd.right,
                count: nd.count,
                mom: m,
                opened: true,
                requested: false,
                parts: Parts::None,
            },
        );
    }
    let (first, end) = (d.first, d.first + d.n_local as u64);
    let top_start: HashMap<u32, u64> = d.top.iter().map(|(g, nd)| (*g, nd.start as u64)).collect();
    // a target holds own particles: an own node, or a top node over some
    let wanted = |known: &HashMap<u32, Known>, a: u32| match known.get(&a) {
        Some(k) => top_start
            .get(&a)
            .is_some_and(|&s| d.n_local > 0 && s < end && s + k.count as u64 > first),
        None => own.local(a).is_some(),
    };

    // the dry walk, round by round
    let r = c.size();
    let mut stack = vec![(0u32, 0u32)];
    let mut got_parts: Vec<PartRec> = Vec::new();
    let (mut rounds, mut nodes_in) = (0u32, 0u64);
    loop {
        let mut req: Vec<Vec<u32>> = vec![Vec::new(); r];
        let mut parked = Vec::new();
        while let Some((a, b)) = stack.pop() {
            if !wanted(&known, a) || own.local(b).is_some() && !known.contains_key(&b) {
                // (an own source subtree is held whole: nothing below it to ask for)
                continue;
            }
            let (ma, la, ra) = match known.get(&a) {
                Some(k) => (k.mom, k.right == 0, k.right),
                None => {
                    let k = own.local(a).expect("an own target");
                    let nd = &d.nodes[(a - d.node_lo) as usize];
                    (mom[k], nd.is_leaf(), nd.right)
                }
            };
            let kb = *known.get(&b).expect("a source the walk reached is known");
            let lb = kb.right == 0;
            match decide_on(theta2, (a, &ma, la), (b, &kb.mom, lb)) {
                Visit::Skip | Visit::Far => {}
                Visit::Near | Visit::SplitB if !kb.opened => {
                    let kb = known.get_mut(&b).expect("known");
                    if lb {
                        // (a leaf of the hydro halo: its particles are here)
                        if let Some(k) = local_of(b).filter(|&k| !local.stub[k]) {
                            kb.opened = true;
                            kb.parts = Parts::Halo(lt.nodes[k].start);
                            continue;
                        }
                    }
                    if !kb.requested {
                        kb.requested = true;
                        req[owner(d, b)].push(if lb { b | LEAF } else { b });
                    }
                    parked.push((a, b));
                }
                Visit::Near => {}
                Visit::SplitB => {
                    stack.push((a, kb.right));
                    stack.push((a, b + 1));
                }
                Visit::SplitA => {
                    stack.push((ra, b));
                    stack.push((a + 1, b));
                }
                Visit::SplitSelf => {
                    let (c1, c2) = (a + 1, ra);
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
        let send: Vec<Vec<u8>> = req.iter().map(|q| as_bytes(q).to_vec()).collect();
        let asks = c.all_to_all(&send);
        let replies: Vec<Vec<u8>> = asks
            .iter()
            .map(|b| reply(d, lt, &own, p, mom, &from_bytes::<u32>(b)))
            .collect();
        let got = c.all_to_all(&replies);
        for (q, bytes) in got.iter().enumerate() {
            let mut at = 0;
            for &x in &req[q] {
                let g = x & !LEAF;
                if x & LEAF != 0 {
                    let n = known[&g].count as usize;
                    let sz = std::mem::size_of::<PartRec>();
                    let parts = from_bytes::<PartRec>(&bytes[at..at + n * sz]);
                    at += n * sz;
                    let kg = known.get_mut(&g).expect("known");
                    kg.parts = Parts::Got(got_parts.len() as u32);
                    kg.opened = true;
                    got_parts.extend(parts);
                } else {
                    let sz = std::mem::size_of::<NodeRec>();
                    let kids = from_bytes::<NodeRec>(&bytes[at..at + 2 * sz]);
                    at += 2 * sz;
                    for kid in &kids {
                        known.insert(kid.g, unknown(kid));
                    }
                    nodes_in += 2;
                    known.get_mut(&g).expect("known").opened = true;
                }
            }
            debug_assert_eq!(at, bytes.len());
        }
        stack = parked;
    }
    assemble(
        (d, local, lt),
        p,
        mom,
        &own,
        &known,
        &got_parts,
        rounds,
        nodes_in,
    )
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
    known: &HashMap<u32, Known>,
    got: &[PartRec],
    rounds: u32,
    nodes_in: u64,
) -> Essential {
    let mut gs: Vec<u32> = known.keys().copied().collect();
    gs.extend(own.lo..own.lo + own.n);
    gs.sort_unstable();
    gs.dedup();
    let m = gs.len();
    let index = |g: u32| gs.binary_search(&g).expect("a child of a held node") as u32;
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
        for i in from..from + n {
            ep.pos.push(p.pos[i]);
            ep.h.push(p.h[i]);
            ep.itype.push(p.itype[i]);
        }
    };
    for (e, &g) in gs.iter().enumerate() {
        let nd = &mut nodes[e];
        let start = ep.pos.len() as u32;
        match (known.get(&g), own.local(g)) {
            (Some(k), _) => {
                emom[e] = k.mom;
                count[e] = k.count;
                if let Ok(l) = local.global.binary_search(&g) {
                    (nd.lo, nd.hi, nd.hmax) = (lt.nodes[l].lo, lt.nodes[l].hi, lt.nodes[l].hmax);
                }
                nd.start = start;
                if k.right != 0 {
                    // (an unopened internal node stays a stub: the walk never opens it)
                    if k.opened {
                        nd.right = index(k.right);
                    }
                } else {
                    let n = k.count as usize;
                    match k.parts {
                        Parts::None => {}
                        Parts::Halo(i) => push_local(&mut ep, i as usize, n),
                        Parts::Got(j) => {
                            for x in &got[j as usize..j as usize + n] {
                                ep.pos.push(V3::new(x.pos[0], x.pos[1], x.pos[2]));
                                ep.h.push(x.h);
                                ep.itype.push(x.itype as u8);
                            }
                        }
                    }
                    if !matches!(k.parts, Parts::None) {
                        nd.count = k.count;
                        leaves.push(e as u32);
                    }
                }
            }
            (None, Some(l)) => {
                let ln = &lt.nodes[l];
                emom[e] = mom[l];
                count[e] = ln.count;
                (nd.lo, nd.hi, nd.hmax) = (ln.lo, ln.hi, ln.hmax);
                nd.start = start;
                if ln.is_leaf() {
                    own_start.get_or_insert(start as usize);
                    push_local(&mut ep, ln.start as usize, ln.count as usize);
                    nd.count = ln.count;
                    leaves.push(e as u32);
                } else {
                    nd.right = index(d.nodes[(g - d.node_lo) as usize].right);
                }
            }
            (None, None) => unreachable!("node {g} neither own nor known"),
        }
    }
    // internal nodes' particle runs, from their children
    for k in (0..m).rev() {
        if !nodes[k].is_leaf() {
            let (l, r) = (nodes[k + 1], nodes[nodes[k].right as usize]);
            nodes[k].start = l.start;
            nodes[k].count = l.count + r.count;
        }
    }
    let n_own = d.n_local;
    let first = own_start.unwrap_or(0);
    let own_range = first..first + n_own;
    let tree = Tree { nodes, leaves };
    let mut active = ActiveSet {
        mask: vec![false; ep.pos.len()],
        ..Default::default()
    };
    active.mask[own_range.clone()].fill(true);
    active.mark_nodes(&tree);
    let particles_in = got.len() as u64;
    Essential {
        tree,
        mom: emom,
        count,
        parts: ep,
        own: own_range,
        active,
        rounds,
        nodes_in,
        particles_in,
    }
}

#[cfg(test)]
mod tests {
    use super::super::comm::on_threads;
    use super::super::tree::build;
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
                let mine: Vec<usize> = (0..n).filter(|&i| i % r == c.rank()).collect();
                let p: Vec<V3> = mine.iter().map(|&i| pos[i]).collect();
                let g: Vec<u64> = mine.iter().map(|&i| i as u64).collect();
                let hh: Vec<f64> = mine.iter().map(|&i| h[i]).collect();
                let d = build(c, &p, &g, &vec![1; p.len()], &[]);
                let (p, hh) = (d.migrate(c, &p), d.migrate(c, &hh));
                let loc = Local::build(c, &d, &p, &hh, &dom, 2.0, 1.0);
                let mut lp = Particles {
                    pos: loc.halo(c, &p),
                    h: loc.halo(c, &hh),
                    ..Default::default()
                };
                lp.itype = vec![1; lp.pos.len()];
                lp.massoftype = whole.massoftype;
                let mom = moments::build(&loc.tree, &lp);
                let e = essential(c, (&d, &loc, &loc.tree), &lp, &mom, theta);
                let ne = e.parts.len();
                let (mut a, mut ph) = (vec![V3::zeros(); ne], Vec::new());
                let only = Only {
                    active: &e.active,
                    mom: &e.mom,
                };
                let w = Whole { n, count: &e.count };
                gravity_of_part(&e.parts, &e.tree, theta, 1.0, &mut a, &mut ph, only, w);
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
}
