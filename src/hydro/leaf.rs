//! One tree leaf's neighbour candidates, shared by the density and force passes: the tree walk
//! around the leaf's box, then the particles that can be inside a kernel of the leaf — live
//! (accreted particles take no part) and within reach of the box, the reach being a fixed
//! radius (the density pass's gather) or, for the symmetric force pass, also R h of the
//! candidate's own kernel — with their separations from the leaf centre (minimum image) as
//! structure-of-arrays for the distance sweep (select.rs) and their indices. Each pass then
//! gathers what its pair terms read of the kept candidates by index.
//!
//! Every candidate is written at a cursor that advances only for those kept (no branch to
//! mispredict), and the arrays are only ever grown (refilling them per leaf would cost a memset
//! each time): entries from `len` on are stale. The pass's own arrays are then gathered for
//! the kept candidates alone (in the force pass, three divisions each).

use super::select::grow;
use crate::boundary::Domain;
use crate::particles::{Particles, V3};
use crate::tree::{Tree, candidates, point_box_gap2};

/// What a pass gathers of each kept candidate besides its separation.
pub trait Payload {
    /// Fill the pass's arrays for these candidates (particle indices), slot j for `kept[j]`.
    fn gather(&mut self, kept: &[u32]);
}

#[derive(Default)]
pub struct LeafCandidates {
    stack: Vec<u32>,
    /// The kept candidates' particle indices (the first `len`).
    pub idx: Vec<u32>,
    /// Their separations x_b − c from the leaf centre c (minimum image).
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    /// Candidates kept.
    pub len: usize,
    /// Periodic lengths to fold pair separations with (a leaf wide against the box).
    pub fold: Option<[f64; 3]>,
}

impl LeafCandidates {
    /// The candidates of the box (centre `c`, half-widths `hw`) within `radius` of it, or with
    /// `SYMMETRIC` also within `per_h` h_b of it (the force pass: pairs within either kernel).
    /// The pass's own per-candidate arrays ([`Payload`]) are then gathered for the kept ones.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn fill_with<const SYMMETRIC: bool>(
        &mut self,
        p: &Particles,
        dom: &Domain,
        tree: &Tree,
        c: &[f64; 3],
        hw: &[f64; 3],
        radius: f64,
        per_h: f64,
        payload: &mut impl Payload,
    ) {
        candidates(
            tree,
            dom,
            c,
            hw,
            radius,
            per_h,
            &mut self.stack,
            &mut self.idx,
        );
        let cv = V3::new(c[0], c[1], c[2]);
        let n = self.idx.len();
        grow(&mut self.x, n);
        grow(&mut self.y, n);
        grow(&mut self.z, n);
        let mut kept = 0;
        let mut hmax: f64 = 0.0;
        {
            // the arrays as slices of their own, so that no store through one makes the
            // compiler load another's pointer again
            let (idx, x, y, z) = (
                &mut self.idx[..n],
                &mut self.x[..n],
                &mut self.y[..n],
                &mut self.z[..n],
            );
            let (pos, h) = (&p.pos[..], &p.h[..]);
            let sep = dom.separator();
            for k in 0..n {
                // SAFETY: kept ≤ k < n, the length of every slice here; b is a particle
                // index from the tree, below p.len()
                unsafe {
                    let b = *idx.get_unchecked(k) as usize;
                    let d = sep.sep(pos.get_unchecked(b), &cv);
                    let hb = *h.get_unchecked(b);
                    let reach = if SYMMETRIC {
                        radius.max(per_h * hb)
                    } else {
                        radius
                    };
                    let keep = (hb > 0.0) & (point_box_gap2(&d, hw) < reach * reach);
                    if SYMMETRIC {
                        // (a kept candidate's h, else 0: no branch)
                        hmax = hmax.max(hb * keep as u8 as f64);
                    }
                    *idx.get_unchecked_mut(kept) = b as u32;
                    *x.get_unchecked_mut(kept) = d[0];
                    *y.get_unchecked_mut(kept) = d[1];
                    *z.get_unchecked_mut(kept) = d[2];
                    kept += keep as usize;
                }
            }
        }
        // what the pass reads of them, for the kept ones only
        payload.gather(&self.idx[..kept]);
        self.len = kept;
        self.fold = dom.fold_lengths(hw, radius.max(per_h * hmax));
    }

    /// The kept candidates' indices.
    #[inline]
    pub fn kept(&self) -> &[u32] {
        &self.idx[..self.len]
    }
}
