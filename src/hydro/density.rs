//! Density and smoothing length by the grad-h iteration — physics.md "Density and smoothing
//! length"; Price (2012) eqs. 10–13, Price et al. (2018) §2.1.
//!
//! ρ_a = Σ_b m_b W(r_ab, h_a) with h_a = h_fact (m_a/ρ_a)^{1/3}: Newton–Raphson on
//! g(h) = ρ_sum(h) − m (h_fact/h)³ to |Δh|/h < tolh, bisection when Newton fails. Then
//! Ω_a = 1 + h_a/(3ρ_a) Σ_b m_b ∂W_ab/∂h_a, ∇·v_a and ∇×v_a (Price 2012 eqs. 28–29).
//!
//! Work is per tree leaf: one candidate search with a radius enlarged by [`ENLARGE`] over the
//! leaf's largest h, so that h may grow during the iteration without a second walk. The loops
//! are generic over the kernel.

use crate::boundary::Domain;
use crate::error::{Error, Result};
use crate::gravity::softening;
use crate::kernel::{Cubic, Kernel, KernelKind, Quintic};
use crate::parallel::DisjointSlice;
use crate::particles::{Particles, V3};
use crate::tree::{Tree, candidates, point_box_gap2};
use rayon::prelude::*;

/// Search radius of a leaf's candidate list, in units of 2 h_max of the leaf.
pub const ENLARGE: f64 = 1.2;
const MAX_NEWTON: usize = 30;

/// What the density pass computes per particle.
#[derive(Default, Clone)]
pub struct DensityOut {
    pub h: Vec<f64>,
    pub rho: Vec<f64>,
    pub omega: Vec<f64>,
    pub divv: Vec<f64>,
    pub curlv: Vec<V3>,
    /// Neighbours within the kernel support (self included).
    pub nneigh: Vec<u32>,
    /// Gravity's grad-h term ζ = (∂h/∂ρ) Σ_b m_b ∂φ_ab/∂h (Price & Monaghan 2007 eq. 26);
    /// empty without self-gravity.
    pub zeta: Vec<f64>,
}

impl DensityOut {
    pub fn resize(&mut self, n: usize) {
        self.h.resize(n, 0.0);
        self.rho.resize(n, 0.0);
        self.omega.resize(n, 1.0);
        self.divv.resize(n, 0.0);
        self.curlv.resize(n, V3::zeros());
        self.nneigh.resize(n, 0);
    }
    fn resize_zeta(&mut self, n: usize, on: bool) {
        if on {
            self.zeta.resize(n, 0.0);
        } else {
            self.zeta.clear();
        }
    }
}

/// Candidate data cached for one leaf: positions relative to the leaf centre (minimum image
/// already applied), velocities and masses.
#[derive(Default)]
struct Cache {
    stack: Vec<u32>,
    idx: Vec<u32>,
    x: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
    m: Vec<f64>,
    /// Periodic lengths to fold pair separations with (a leaf wide against the box).
    fold: Option<[f64; 3]>,
}

impl Cache {
    fn fill(
        &mut self,
        p: &Particles,
        dom: &Domain,
        tree: &Tree,
        c: &[f64; 3],
        hw: &[f64; 3],
        radius: f64,
    ) {
        candidates(
            tree,
            dom,
            c,
            hw,
            radius,
            0.0,
            &mut self.stack,
            &mut self.idx,
        );
        self.x.clear();
        self.v.clear();
        self.m.clear();
        self.fold = dom.fold_lengths(hw, radius);
        let cv = V3::new(c[0], c[1], c[2]);
        for &b in &self.idx {
            let b = b as usize;
            if p.h[b] <= 0.0 {
                continue; // accreted particles take no part
            }
            let d = dom.sep(&p.pos[b], &cv);
            let d = [d[0], d[1], d[2]];
            // the walk returns whole leaves: keep only particles that can be inside a kernel
            if point_box_gap2(&d, hw) >= radius * radius {
                continue;
            }
            self.x.push(d);
            let vb = &p.vel[b];
            self.v.push([vb[0], vb[1], vb[2]]);
            self.m.push(p.mass(b));
        }
    }
}

/// Kernel sums for one particle at one h.
#[derive(Default, Clone, Copy)]
struct Sums {
    rho: f64,
    drhodh: f64,
    /// Σ m_b (v_ab · r̂) F_ab
    divsum: f64,
    /// Σ m_b (v_ab × r̂) F_ab
    curlsum: [f64; 3],
    /// Σ m_b ∂φ_ab/∂h (self-gravity only)
    dphidh: f64,
    n: u32,
}

#[inline]
fn sums<K: Kernel, const FOLD: bool>(
    xi: &[f64; 3],
    vi: &[f64; 3],
    h: f64,
    c: &Cache,
    grav: bool,
) -> Sums {
    let hi1 = 1.0 / h;
    let hi21 = hi1 * hi1;
    let h4 = K::RADKERN2 * h * h;
    let mut s = Sums::default();
    for k in 0..c.x.len() {
        let mut d = [xi[0] - c.x[k][0], xi[1] - c.x[k][1], xi[2] - c.x[k][2]];
        // (a copy of this loop per FOLD: the usual one tests nothing per pair)
        if FOLD && let Some(l) = &c.fold {
            crate::boundary::fold(&mut d, l);
        }
        let [dx, dy, dz] = d;
        let r2 = dx * dx + dy * dy + dz * dz;
        if r2 >= h4 {
            continue;
        }
        let q2 = r2 * hi21;
        let q = q2.sqrt();
        let (f, df) = K::f_and_df(q);
        let m = c.m[k];
        s.rho += m * f;
        s.drhodh -= m * (3.0 * f + q * df);
        s.n += 1;
        if grav {
            // ∂φ/∂h = −[ψ(q) + q ψ'(q)]/h²; the 1/h² is applied below
            s.dphidh -= m * (softening::psi_plus_q_dpsi(q));
        }
        if r2 > 0.0 {
            // (v_ab · r̂) F with r̂ = dx/r and F = df/h⁴: fold 1/r = 1/(q h)
            let fr = m * df / q; // × 1/h⁵ later
            let dvx = vi[0] - c.v[k][0];
            let dvy = vi[1] - c.v[k][1];
            let dvz = vi[2] - c.v[k][2];
            s.divsum += fr * (dvx * dx + dvy * dy + dvz * dz);
            s.curlsum[0] += fr * (dvy * dz - dvz * dy);
            s.curlsum[1] += fr * (dvz * dx - dvx * dz);
            s.curlsum[2] += fr * (dvx * dy - dvy * dx);
        }
    }
    let h3 = h * h * h;
    s.rho *= K::CNORM / h3;
    s.drhodh *= K::CNORM / (h3 * h);
    let g = K::CNORM / (h3 * h * h);
    s.divsum *= g;
    s.curlsum = [s.curlsum[0] * g, s.curlsum[1] * g, s.curlsum[2] * g];
    s.dphidh /= h * h;
    s
}

/// Solve h–ρ for every live particle; `p.h` is the starting guess. Results go to `out`.
#[allow(clippy::too_many_arguments)]
pub fn density(
    p: &Particles,
    tree: &Tree,
    dom: &Domain,
    kernel: KernelKind,
    hfact: f64,
    tolh: f64,
    gravity: bool,
    out: &mut DensityOut,
) -> Result<()> {
    match kernel {
        KernelKind::Cubic => density_k::<Cubic>(p, tree, dom, hfact, tolh, gravity, out),
        KernelKind::Quintic => density_k::<Quintic>(p, tree, dom, hfact, tolh, gravity, out),
    }
}

fn density_k<K: Kernel>(
    p: &Particles,
    tree: &Tree,
    dom: &Domain,
    hfact: f64,
    tolh: f64,
    grav: bool,
    out: &mut DensityOut,
) -> Result<()> {
    let n = p.len();
    out.resize(n);
    out.resize_zeta(n, grav);
    let oh = DisjointSlice::new(&mut out.h);
    let orho = DisjointSlice::new(&mut out.rho);
    let oom = DisjointSlice::new(&mut out.omega);
    let odiv = DisjointSlice::new(&mut out.divv);
    let ocurl = DisjointSlice::new(&mut out.curlv);
    let onn = DisjointSlice::new(&mut out.nneigh);
    let ozeta = DisjointSlice::new(&mut out.zeta);
    let failed: Option<usize> = tree
        .leaves
        .par_iter()
        .map_init(
            || (Cache::default(), Cache::default()),
            |(cache, own), &leaf| {
                let nd = &tree.nodes[leaf as usize];
                let c = nd.centre();
                let hw = nd.half();
                let radius = K::RADKERN * nd.hmax * ENLARGE;
                cache.fill(p, dom, tree, &c, &hw, radius);
                let cv = V3::new(c[0], c[1], c[2]);
                for i in nd.start as usize..(nd.start + nd.count) as usize {
                    if p.h[i] <= 0.0 {
                        // accreted: keep its (negative) h, which the caller copies back; every
                        // output is written each pass (the caller swaps these buffers with the
                        // state's, so nothing may be left from an earlier pass)
                        // SAFETY: particle i belongs to this leaf only
                        unsafe {
                            oh.set(i, p.h[i]);
                            orho.set(i, 0.0);
                            oom.set(i, 1.0);
                            odiv.set(i, 0.0);
                            ocurl.set(i, V3::zeros());
                            onn.set(i, 0);
                            if grav {
                                ozeta.set(i, 0.0);
                            }
                        }
                        continue;
                    }
                    let d = dom.sep(&p.pos[i], &cv);
                    let xi = [d[0], d[1], d[2]];
                    let vi = [p.vel[i][0], p.vel[i][1], p.vel[i][2]];
                    let m = p.mass(i);
                    let Some((h, s)) = solve_h::<K>(
                        p, dom, tree, i, &xi, &vi, m, hfact, tolh, radius, grav, cache, own,
                    ) else {
                        return Some(i);
                    };
                    let rho = m * (hfact / h).powi(3);
                    let omega = 1.0 + h / (3.0 * rho) * s.drhodh;
                    let f = -1.0 / (omega * rho);
                    // SAFETY: particle i belongs to this leaf only
                    unsafe {
                        oh.set(i, h);
                        orho.set(i, rho);
                        oom.set(i, omega);
                        odiv.set(i, f * s.divsum);
                        ocurl.set(
                            i,
                            V3::new(f * s.curlsum[0], f * s.curlsum[1], f * s.curlsum[2]),
                        );
                        onn.set(i, s.n);
                        if grav {
                            // ∂h/∂ρ = −h/(3ρ)
                            ozeta.set(i, -h / (3.0 * rho) * s.dphidh);
                        }
                    }
                }
                None
            },
        )
        .find_any(|r| r.is_some())
        .flatten();
    if let Some(i) = failed {
        return Err(Error::Run(format!(
            "h–rho iteration failed for particle {} at ({:.4e}, {:.4e}, {:.4e}), h = {:.4e}",
            p.iorig[i], p.pos[i][0], p.pos[i][1], p.pos[i][2], p.h[i]
        )));
    }
    Ok(())
}

/// Newton–Raphson on g(h) with a bisection fallback; returns the accepted h and the sums at it.
#[allow(clippy::too_many_arguments)]
fn solve_h<K: Kernel>(
    p: &Particles,
    dom: &Domain,
    tree: &Tree,
    i: usize,
    xi: &[f64; 3],
    vi: &[f64; 3],
    m: f64,
    hfact: f64,
    tolh: f64,
    radius: f64,
    grav: bool,
    cache: &Cache,
    own: &mut Cache,
) -> Option<(f64, Sums)> {
    let hf3 = m * hfact * hfact * hfact;
    // the leaf cache serves while 2h fits in its radius; beyond, a search of our own
    let mut own_radius = 0.0;
    let centre = p.pos[i];
    let eval = |h: f64, own: &mut Cache, own_radius: &mut f64| -> Sums {
        if K::RADKERN * h <= radius {
            if cache.fold.is_some() {
                sums::<K, true>(xi, vi, h, cache, grav)
            } else {
                sums::<K, false>(xi, vi, h, cache, grav)
            }
        } else {
            if K::RADKERN * h > *own_radius {
                *own_radius = K::RADKERN * h * ENLARGE;
                let c = [centre[0], centre[1], centre[2]];
                own.fill(p, dom, tree, &c, &[0.0; 3], *own_radius);
            }
            // own cache positions are relative to the particle itself
            if own.fold.is_some() {
                sums::<K, true>(&[0.0; 3], vi, h, own, grav)
            } else {
                sums::<K, false>(&[0.0; 3], vi, h, own, grav)
            }
        }
    };
    let mut h = p.h[i];
    for _ in 0..MAX_NEWTON {
        let s = eval(h, own, &mut own_radius);
        let rho_h = hf3 / (h * h * h);
        let g = s.rho - rho_h;
        let dg = s.drhodh + 3.0 * rho_h / h;
        if dg <= 0.0 || !dg.is_finite() {
            break;
        }
        let hnew = (h - g / dg).clamp(0.5 * h, 2.0 * h);
        if ((hnew - h) / h).abs() < tolh {
            return Some((h, s));
        }
        h = hnew;
    }
    // bisection on g(h): g < 0 for small h (self term alone is too small), g > 0 for large h
    let g = |h: f64, own: &mut Cache, orad: &mut f64| eval(h, own, orad).rho - hf3 / (h * h * h);
    let (mut lo, mut hi) = (p.h[i], p.h[i]);
    let mut k = 0;
    while g(lo, own, &mut own_radius) > 0.0 {
        lo *= 0.5;
        k += 1;
        if k > 60 {
            return None;
        }
    }
    k = 0;
    while g(hi, own, &mut own_radius) < 0.0 {
        hi *= 2.0;
        k += 1;
        if k > 60 {
            return None;
        }
    }
    for _ in 0..200 {
        if (hi - lo) / lo < tolh {
            break;
        }
        let mid = 0.5 * (lo + hi);
        if g(mid, own, &mut own_radius) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let h = 0.5 * (lo + hi);
    Some((h, eval(h, own, &mut own_radius)))
}
