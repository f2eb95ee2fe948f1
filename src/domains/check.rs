//! `sph analyse domains <dump>`: a dump's particles decomposed across the ranks of this run as
//! the distributed-memory stage does it (issue 18) — each rank starting from a contiguous run
//! of the file's particles, the tree built across the ranks ([`super::tree::build`]), the
//! particles moved to their units' owners, each rank's local tree and halo
//! ([`super::local::Local`]) — checked against the one-rank tree of the same particles (every
//! rank reads the whole dump for that): the same nodes, each particle in the same place, and
//! every own leaf's neighbour candidates the same. Reports each rank's particles, halo and the
//! bytes it sent, counted by the exchanges themselves.

use super::local::{Local, kept};
use super::tree::build;
use crate::error::{Error, Result};
use crate::io::snapshot::{from_dump, read_dump};
use crate::particles::V3;
use crate::tree::{Tree, candidates};
use std::fmt::Write;
use std::path::Path;

/// What one rank found, gathered to every rank as numbers.
const FIELDS: usize = 9;

pub fn report(path: &Path) -> Result<String> {
    let ranks = crate::ranks::world();
    let c = ranks;
    let st = from_dump(&read_dump(path)?, path)?;
    let (pos, h) = (&st.parts.pos, &st.parts.h);
    let n = pos.len();
    let (me, r) = (c.rank(), c.size());
    let kern = crate::kernel::KernelKind::Cubic.radkern();

    // this rank's start: a contiguous run of the file's particles
    let mine = n * me / r..n * (me + 1) / r;
    let p0: Vec<V3> = pos[mine.clone()].to_vec();
    let h0: Vec<f64> = h[mine.clone()].to_vec();
    let g0: Vec<u64> = (mine.start as u64..mine.end as u64).collect();
    let sent0 = c.stats().bytes_sent;
    let t0 = std::time::Instant::now();
    let d = build(c, &p0, &g0, &vec![1; p0.len()], &[]);
    let (p1, h1, g1) = (d.migrate(c, &p0), d.migrate(c, &h0), d.migrate(c, &g0));
    let t_build = t0.elapsed().as_secs_f64();
    let sent_build = c.stats().bytes_sent - sent0;
    let t1 = std::time::Instant::now();
    let loc = Local::build(c, &d, &p1, &h1, &st.domain, kern, 1.0);
    let lp = loc.halo(c, &p1);
    let lh = loc.halo(c, &h1);
    let t_local = t1.elapsed().as_secs_f64();
    let sent_local = c.stats().bytes_sent - sent0 - sent_build;

    // against one rank's tree of the same particles
    let (mut serial, order) = Tree::build(pos);
    let sp: Vec<V3> = order.iter().map(|&k| pos[k as usize]).collect();
    let sh: Vec<f64> = order.iter().map(|&k| h[k as usize]).collect();
    serial.refit(&sp, &sh);
    let mut wrong = None;
    for (k, nd) in d.nodes.iter().enumerate() {
        let s = &serial.nodes[d.node_lo as usize + k];
        if (nd.lo, nd.hi, nd.start, nd.count, nd.right) != (s.lo, s.hi, s.start, s.count, s.right) {
            wrong.get_or_insert(format!("node {} differs", d.node_lo as usize + k));
        }
    }
    for (k, &g) in g1.iter().enumerate() {
        if g != u64::from(order[d.first as usize + k]) {
            wrong.get_or_insert(format!(
                "particle {} of the tree order is file particle {g}, not {}",
                d.first as usize + k,
                order[d.first as usize + k]
            ));
        }
    }
    for (x, &gi) in lp.iter().zip(&loc.gidx) {
        if *x != sp[gi as usize] {
            wrong.get_or_insert(format!("halo particle {gi} has the wrong position"));
        }
    }
    let (mut stack, mut got, mut want) = (Vec::new(), Vec::new(), Vec::new());
    let (mut leaves, mut short) = (0u64, 0u64);
    for &k in &loc.tree.leaves {
        let nd = loc.tree.nodes[k as usize];
        if !loc.own.contains(&(nd.start as usize)) {
            continue;
        }
        leaves += 1;
        let (cc, hw, radius) = (nd.centre(), nd.half(), kern * nd.hmax);
        for f in [0.0, kern] {
            if loc.reaches_stub(&loc.tree, &st.domain, &cc, &hw, radius, f, &mut stack) {
                short += 1;
                continue;
            }
            candidates(
                &loc.tree, &st.domain, &cc, &hw, radius, f, &mut stack, &mut got,
            );
            candidates(
                &serial, &st.domain, &cc, &hw, radius, f, &mut stack, &mut want,
            );
            // (the halo holds the candidates a pass keeps, not whole leaves)
            let b = (&cc, &hw);
            let got = kept(&st.domain, (&lp, &lh), b, radius, f, &got);
            let want = kept(&st.domain, (&sp, &sh), b, radius, f, &want);
            if !got
                .iter()
                .map(|&i| loc.gidx[i as usize] as u32)
                .eq(want.iter().copied())
            {
                wrong.get_or_insert(format!(
                    "leaf {}: candidates differ",
                    loc.global[k as usize]
                ));
            }
        }
    }
    ranks.agree(match wrong {
        Some(w) => Err(Error::Run(format!(
            "sph analyse domains {}: {w} from one rank's",
            path.display()
        ))),
        None => Ok(()),
    })?;
    let stubs = loc.stub.iter().filter(|&&s| s).count();
    let row = [
        d.n_local as f64,
        loc.own.len() as f64,
        (loc.gidx.len() - loc.own.len()) as f64,
        stubs as f64,
        leaves as f64,
        short as f64,
        sent_build as f64,
        sent_local as f64,
        t_build + t_local,
    ];
    let all = ranks.gather(&row);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {n} particles on {r} rank{}; {} units below a top of {} nodes",
        path.display(),
        if r == 1 { "" } else { "s" },
        d.units.len(),
        d.top.len()
    );
    let _ = writeln!(
        s,
        "the tree, each particle's place and every own leaf's candidates: the same as one rank's"
    );
    let _ = writeln!(
        s,
        "{:>5} {:>10} {:>10} {:>8} {:>8} {:>12} {:>12} {:>8}",
        "rank", "particles", "halo", "stubs", "short", "bytes build", "bytes halo", "s"
    );
    for q in 0..r {
        let v = &all[FIELDS * q..FIELDS * (q + 1)];
        let _ = writeln!(
            s,
            "{q:>5} {:>10} {:>10} {:>8} {:>8} {:>12} {:>12} {:>8.3}",
            v[0], v[2], v[3], v[5], v[6], v[7], v[8]
        );
    }
    let _ = writeln!(
        s,
        "(halo: particles imported for kernels reaching from the rank's own; short: own-leaf searches, \
         2 h_max and the symmetric force search, that reach past the halo (h grown); bytes: sent to \
         other ranks by the build and its move of positions, h and indices, and by the halo's \
         building and one exchange of positions)"
    );
    Ok(s)
}
