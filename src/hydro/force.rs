//! Momentum and energy equations in Phantom's grad-h form with signal-velocity artificial
//! viscosity and artificial conductivity — physics.md "Momentum and energy", "Artificial
//! viscosity"; Price (2012) eqs. 34–35, Price et al. (2018) eqs. 34–43.
//!
//! dv_a/dt = −Σ_b m_b [(P_a + q^a_ab)/(Ω_a ρ_a²) F_a + (P_b + q^b_ab)/(Ω_b ρ_b²) F_b] r̂,
//! q^a_ab = −½ ρ_a v_sig,a (v_ab·r̂) for approaching pairs, v_sig,a = α_a c_s,a + β |v_ab·r̂|;
//! du_a/dt = P_a/(Ω_a ρ_a²) Σ_b m_b (v_ab·r̂) F_a + Λ_shock + Λ_cond (adiabatic only).
//! Pairs are all (a, b) within the kernel support of either h_a or h_b; the sum is symmetric,
//! so momentum and energy are conserved to round-off. With `av_reconstruct` the viscosity's
//! v_ab·r̂ is replaced by the jump of velocities reconstructed to the pair's midpoint
//! ([`reconstructed_projv`]); the work it does is still q v_ab·r̂, so energy stays conserved.
//!
//! Work is per tree leaf: the leaf's candidates (whole leaves within reach) are cached with
//! what the pair terms read of them; each particle picks its partners from them (select.rs)
//! and sums the pair terms four partners at a time in AVX lanes (crate::lanes), with selects
//! where the scalar form had branches.

use super::leaf::{LeafCandidates, Payload};
use super::select;
use crate::boundary::Domain;
use crate::gravity::softening;
use crate::kernel::{Kernel, KernelKind};
use crate::lanes::{F4, LANES};
use crate::parallel::DisjointSlice;
use crate::particles::{Particles, V3};
use crate::tree::active::{leaf_box, leaves, wants, wants_node};
use crate::tree::{ActiveSet, Tree};
use rayon::prelude::*;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU8, Ordering};

/// Per-particle quantities the force pass reads (from the density pass and the EOS), borrowed.
#[derive(Clone, Copy)]
pub struct ForceIn<'a> {
    pub rho: &'a [f64],
    pub omega: &'a [f64],
    pub pressure: &'a [f64],
    pub cs: &'a [f64],
    /// Gravity's grad-h term ζ per particle (empty without self-gravity).
    pub zeta: &'a [f64],
    /// Symmetric velocity gradient per particle (xx, yy, zz, xy, xz, yz), for the
    /// reconstruction in the viscosity (empty when it is off).
    pub gradv: &'a [[f64; 6]],
    /// Only these particles (individual timesteps; None: all); the others' outputs are left
    /// as they are.
    pub active: Option<&'a ActiveSet>,
    /// The timestep bins, for the limiter (individual timesteps).
    pub bins: Option<Bins<'a>>,
}

/// What the force pass does for the timestep limiter (Saitoh & Makino 2009; Phantom's force):
/// each active particle's largest neighbour bin goes to [`ForceOut::nbin`], and each neighbour
/// is flagged in `wake` with the active particle's bin − 1 (a maximum, so the result does not
/// depend on the order the threads reach it); the particles flagged first in this pass are
/// added to `flagged` (in no set order), so that the integrator visits them alone.
#[derive(Clone, Copy)]
pub struct Bins<'a> {
    pub ibin: &'a [u8],
    pub wake: &'a [AtomicU8],
    pub flagged: &'a Mutex<Vec<u32>>,
}

/// Options of the force pass.
#[derive(Clone, Copy, Debug)]
pub struct ForceOpts {
    pub beta: f64,
    /// Evolve u (adiabatic): compute du/dt.
    pub energy: bool,
    /// Conductivity parameter α_u (0 = off).
    pub alphau: f64,
    /// Use |v_ab·r̂| as the conductivity signal speed (with self-gravity, as Phantom today).
    pub cond_vsig_velocity: bool,
    pub kernel: KernelKind,
    /// G in code units when self-gravity is on (adds the ζ/Ω softening-gradient terms).
    pub gravity_g: Option<f64>,
    /// The viscosity sees velocities reconstructed to the pair's midpoint (`av_reconstruct`):
    /// Some(η_crit), the pair separation in units of h below which the reconstruction is faded
    /// out (1/h_fact, the mean spacing). Needs `ForceIn::gradv`.
    pub reconstruct: Option<f64>,
}

#[derive(Default, Clone)]
pub struct ForceOut {
    pub acc: Vec<V3>,
    pub dudt: Vec<f64>,
    /// Largest signal speed over each particle's neighbours (for the Courant condition).
    pub vsigmax: Vec<f64>,
    /// Softening correction to the gravitational potential (self-gravity only; 0 for particles
    /// that do not move).
    pub dpot: Vec<f64>,
    /// Largest timestep bin among each active particle's neighbours (with [`ForceIn::bins`]).
    pub nbin: Vec<u8>,
}

/// One leaf's neighbour candidates ([`LeafCandidates`], pairs within either kernel) with what
/// the pair loop reads of them, gathered once per leaf (and the divisions done once per
/// candidate rather than once per pair).
#[derive(Default)]
struct Cache {
    cand: LeafCandidates,
    /// The candidates' masses.
    m: Vec<f64>,
    h: Vec<f64>,
    /// (R h)², the squared kernel support.
    support2: Vec<f64>,
    /// 1/h.
    h1: Vec<f64>,
    /// 1/(Ω ρ²).
    orho2: Vec<f64>,
    /// 1/(Ω ρ).
    orho: Vec<f64>,
    /// ζ/Ω (self-gravity).
    zom: Vec<f64>,
    /// The symmetric velocity gradient (with the reconstruction).
    gradv: Vec<[f64; 6]>,
    /// Neighbours this leaf flagged first for waking (handed to [`Bins::flagged`] at its end).
    flagged: Vec<u32>,
    /// One particle's squared distances to the candidates, and the candidates within reach.
    r2: Vec<f64>,
    sel: Vec<u32>,
}

/// The force pass's [`Payload`]: h and its derived factors, 1/(Ωρ) and 1/(Ωρ²), and the
/// optional ζ/Ω and velocity gradient.
struct Gathered<'a, 'f, K, const RECON: bool> {
    p: &'f Particles,
    fin: &'f ForceIn<'f>,
    gravity: bool,
    c: &'a mut Cache,
    kernel: std::marker::PhantomData<K>,
}

impl<K: Kernel, const RECON: bool> Payload for Gathered<'_, '_, K, RECON> {
    #[inline(always)]
    fn gather(&mut self, kept: &[u32]) {
        let n = kept.len();
        let (fin, c) = (self.fin, &mut *self.c);
        for v in [
            &mut c.m,
            &mut c.h,
            &mut c.support2,
            &mut c.h1,
            &mut c.orho2,
            &mut c.orho,
        ] {
            select::grow(v, n);
        }
        let (h, support2, h1) = (&mut c.h[..n], &mut c.support2[..n], &mut c.h1[..n]);
        let (orho2, orho, m) = (&mut c.orho2[..n], &mut c.orho[..n], &mut c.m[..n]);
        for (j, &b) in kept.iter().enumerate() {
            let b = b as usize;
            m[j] = self.p.mass(b);
            let hb = self.p.h[b];
            let o = 1.0 / (fin.omega[b] * fin.rho[b]);
            h[j] = hb;
            support2[j] = K::RADKERN2 * hb * hb;
            h1[j] = 1.0 / hb;
            orho[j] = o;
            orho2[j] = o / fin.rho[b];
        }
        if self.gravity {
            select::grow(&mut c.zom, n);
            for (z, &b) in c.zom[..n].iter_mut().zip(kept) {
                *z = fin.zeta[b as usize] / fin.omega[b as usize];
            }
        }
        if RECON {
            select::grow(&mut c.gradv, n);
            for (g, &b) in c.gradv[..n].iter_mut().zip(kept) {
                *g = fin.gradv[b as usize];
            }
        }
    }
}

pub fn force(
    p: &Particles,
    tree: &Tree,
    dom: &Domain,
    fin: &ForceIn<'_>,
    opts: ForceOpts,
    out: &mut ForceOut,
) {
    crate::with_kernel!(opts.kernel, K => if opts.reconstruct.is_some() {
        force_k::<K, true>(p, tree, dom, fin, opts, out)
    } else {
        force_k::<K, false>(p, tree, dom, fin, opts, out)
    })
}

/// The velocity jump the viscosity sees, reconstructed to the pair's midpoint (Frontiere,
/// Raskin & Owen 2017 §2.3; Rosswog 2020 eqs. 24–27): v̂_ab = v_ab − ½Φ (G_a + G_b) r_ab, so
/// that a smooth (locally linear) flow — a homologous collapse, Noh's converging inflow — has
/// no jump and no viscous heating, while at a shock the slopes disagree and the limiter
/// Φ = 4 p_a p_b / (p_a + p_b)² (van Leer's, on p = r_ab·G r_ab; 0 when the signs differ)
/// restores the full jump. Φ fades out for pairs closer than η_crit h (particles about to
/// interpenetrate get the full viscosity). Returns v̂_ab·r̂ from v_ab·r̂.
#[inline(always)]
fn reconstructed_projv(projv: F4, pa: F4, pb: F4, rinv: F4, eta: F4, eta_crit: f64) -> F4 {
    let zero = F4::default();
    let prod = pa * pb;
    let sum = pa + pb;
    let phi = zero
        .lt(prod)
        .select(F4::splat(4.0) * prod / (sum * sum), zero);
    // × exp(−((η − η_c)/0.2)²) below η_c (Rosswog 2020 eq. 27), as (1 − y/256)^256 (eight
    // squarings in lanes; within 0.2% of exp(−y) for y ≤ 1, monotone, 0 beyond y = 256)
    let x = (eta - F4::splat(eta_crit)) * F4::splat(5.0);
    let mut e = (F4::splat(1.0) - x * x * F4::splat(1.0 / 256.0)).max(zero);
    for _ in 0..8 {
        e = e * e;
    }
    let phi = eta.lt(F4::splat(eta_crit)).select(phi * e, phi);
    projv - F4::splat(0.5) * phi * sum * rinv
}

/// r_ab·G r_ab for a symmetric G stored as (xx, yy, zz, xy, xz, yz).
#[inline(always)]
fn quad(g: &[f64; 6], d: &[f64; 3]) -> f64 {
    g[0] * d[0] * d[0]
        + g[1] * d[1] * d[1]
        + g[2] * d[2] * d[2]
        + 2.0 * (g[3] * d[0] * d[1] + g[4] * d[0] * d[2] + g[5] * d[1] * d[2])
}

fn force_k<K: Kernel, const RECON: bool>(
    p: &Particles,
    tree: &Tree,
    dom: &Domain,
    fin: &ForceIn<'_>,
    opts: ForceOpts,
    out: &mut ForceOut,
) {
    let n = p.len();
    // the pair loop reads these by particle index unchecked
    assert!(
        [
            fin.rho.len(),
            fin.pressure.len(),
            fin.cs.len(),
            p.alpha.len(),
            p.vel.len()
        ]
        .iter()
        .all(|&l| l >= n)
            && (!opts.energy || p.u.len() >= n),
        "force pass: a per-particle input shorter than the particles"
    );
    out.acc.resize(n, V3::zeros());
    out.vsigmax.resize(n, 0.0);
    if opts.energy {
        out.dudt.resize(n, 0.0);
    } else {
        out.dudt.clear();
    }
    let oacc = DisjointSlice::new(&mut out.acc);
    let odu = DisjointSlice::new(&mut out.dudt);
    if opts.gravity_g.is_some() {
        out.dpot.resize(n, 0.0);
    } else {
        out.dpot.clear();
    }
    let ovs = DisjointSlice::new(&mut out.vsigmax);
    let odpot = DisjointSlice::new(&mut out.dpot);
    if fin.bins.is_some() {
        out.nbin.resize(n, 0);
    }
    let onbin = DisjointSlice::new(&mut out.nbin);
    let active = fin.active;
    let beta = opts.beta;
    let eta_crit = opts.reconstruct.unwrap_or(0.0);
    leaves(tree, active)
        .par_iter()
        .for_each_init(Cache::default, |cache, &leaf| {
            if !wants_node(active, leaf as usize) {
                return;
            }
            let nd = &tree.nodes[leaf as usize];
            let (c, hw, hmax) = leaf_box(active, nd, &p.pos, &p.h);
            // the walk returns whole leaves: keep only particles whose kernel, or the leaf's
            // largest kernel, can reach into the leaf box
            let mut cand = std::mem::take(&mut cache.cand);
            cand.fill_with::<true>(
                p,
                dom,
                tree,
                &c,
                &hw,
                K::RADKERN * hmax,
                K::RADKERN,
                &mut Gathered::<K, RECON> {
                    p,
                    fin,
                    gravity: opts.gravity_g.is_some(),
                    c: cache,
                    kernel: std::marker::PhantomData,
                },
            );
            cache.cand = cand;
            let cv = V3::new(c[0], c[1], c[2]);
            let kept = cache.cand.len;
            let fold = cache.cand.fold;
            for i in nd.start as usize..(nd.start + nd.count) as usize {
                if !wants(active, i) {
                    continue;
                }
                let hi = p.h[i];
                if hi <= 0.0 || !p.is_live_gas(i) {
                    // fixed boundary and accreted particles feel nothing; every output is
                    // written each pass, so none keeps another particle's value from before
                    // the tree reordered them
                    unsafe {
                        oacc.set(i, V3::zeros());
                        if opts.energy {
                            odu.set(i, 0.0);
                        }
                        ovs.set(i, 0.0);
                        if opts.gravity_g.is_some() {
                            odpot.set(i, 0.0);
                        }
                    }
                    continue;
                }
                let d = dom.sep(&p.pos[i], &cv);
                let xi = [d[0], d[1], d[2]];
                let vi = p.vel[i];
                let rhoi = fin.rho[i];
                let omi = fin.omega[i];
                let pri = fin.pressure[i];
                let csi = fin.cs[i];
                let alphai = p.alpha[i];
                let pro2i = pri / (omi * rhoi * rhoi);
                let orhoi = 1.0 / (omi * rhoi);
                let orho2i = orhoi / rhoi;
                let zomi = if opts.gravity_g.is_some() {
                    fin.zeta[i] / omi
                } else {
                    0.0
                };
                let ui = if opts.energy { p.u[i] } else { 0.0 };
                let gai = if RECON { &fin.gradv[i] } else { &[0.0; 6] };
                let hi1 = 1.0 / hi;
                let cnorm_h4_i = K::CNORM * hi1 * hi1 * hi1 * hi1;
                let support2_i = K::RADKERN2 * hi * hi;
                // the candidates within either kernel, picked in two branch-free sweeps
                // (select.rs); the pair loop then runs over these alone, in the candidates' order
                let cand = &cache.cand;
                select::distances2(
                    &xi,
                    (&cand.x[..kept], &cand.y[..kept], &cand.z[..kept]),
                    fold.as_ref(),
                    &mut cache.r2,
                );
                let nsel = select::within_either(
                    &cache.r2,
                    support2_i,
                    &cache.support2[..kept],
                    &mut cache.sel,
                );
                if let Some(bins) = &fin.bins {
                    // the limiter: the neighbours' largest bin, and the neighbours flagged
                    let wake_to = bins.ibin[i].saturating_sub(1);
                    let mut nb = 0u8;
                    for &k in &cache.sel[..nsel] {
                        let b = cache.cand.idx[k as usize] as usize;
                        nb = nb.max(bins.ibin[b]);
                        if bins.ibin[b] < wake_to
                            && bins.wake[b].fetch_max(wake_to, Ordering::Relaxed) == 0
                        {
                            cache.flagged.push(b as u32);
                        }
                    }
                    // SAFETY: particle i belongs to this leaf only
                    unsafe { onbin.set(i, nb) };
                }
                // The pair terms four partners at a time, in AVX lanes (crate::lanes): every
                // lane computes every term — a pair outside one kernel gets zero from it, the
                // particle itself and the padding of the last four (a repeat of the last
                // partner) have zero mass — and the lanes are added in a fixed order at the end,
                // so the sums are the same for any thread count. A partner at the very same
                // position gets no force (1/r taken as 0: no direction) but its softened
                // potential φ(0, h), which the tree leaves out.
                let zero = F4::default();
                let (mut ax, mut ay, mut az) = (zero, zero, zero);
                let (mut du_pdv, mut du_visc, mut du_cond, mut dpot) = (zero, zero, zero, zero);
                let mut vsmax = F4::splat(csi);
                for ch in cache.sel[..nsel].chunks(LANES) {
                    // the lanes' partners (the last repeated as padding), then each quantity
                    // loaded lane by lane straight into a register
                    let ks: [usize; LANES] =
                        std::array::from_fn(|l| ch[l.min(ch.len() - 1)] as usize);
                    let cand = &cache.cand;
                    // SAFETY (the unchecked loads below): each ks[l] is a selected candidate,
                    // below `kept`, to which every cache array was filled, and each bs[l] a
                    // particle index from the tree, below p.len() — the length of every
                    // per-particle array the pass reads
                    let bs: [usize; LANES] =
                        std::array::from_fn(|l| unsafe { *cand.idx.get_unchecked(ks[l]) as usize });
                    // the separations lane by lane, then (a leaf wide against the box)
                    // folded in lanes: each lane's value is boundary::fold's
                    let sep4 =
                        |x: f64, c: &[f64]| F4::from_fn(|l| unsafe { x - c.get_unchecked(ks[l]) });
                    let (mut dx, mut dy, mut dz) = (
                        sep4(xi[0], &cand.x),
                        sep4(xi[1], &cand.y),
                        sep4(xi[2], &cand.z),
                    );
                    if let Some(fl) = &fold {
                        use crate::boundary::fold4;
                        dx = fold4(dx, fl[0]);
                        dy = fold4(dy, fl[1]);
                        dz = fold4(dz, fl[2]);
                    }
                    let by_k = |v: &[f64]| F4::from_fn(|l| unsafe { *v.get_unchecked(ks[l]) });
                    let by_b = |v: &[f64]| F4::from_fn(|l| unsafe { *v.get_unchecked(bs[l]) });
                    let vb: [&V3; LANES] =
                        std::array::from_fn(|l| unsafe { p.vel.get_unchecked(bs[l]) });
                    let dvx = F4::from_fn(|l| vi[0] - vb[l][0]);
                    let dvy = F4::from_fn(|l| vi[1] - vb[l][1]);
                    let dvz = F4::from_fn(|l| vi[2] - vb[l][2]);
                    let mb = F4::from_fn(|l| {
                        if l < ch.len() && bs[l] != i {
                            // SAFETY: ks[l] < kept, as above
                            unsafe { *cache.m.get_unchecked(ks[l]) }
                        } else {
                            0.0
                        }
                    });
                    let (rhoj, prj, csj, alphaj) = (
                        by_b(fin.rho),
                        by_b(fin.pressure),
                        by_b(fin.cs),
                        by_b(&p.alpha),
                    );
                    let (hj, hj1, support2_j) =
                        (by_k(&cache.h), by_k(&cache.h1), by_k(&cache.support2));
                    let (orho2j, orhoj) = (by_k(&cache.orho2), by_k(&cache.orho));
                    let zomj = if opts.gravity_g.is_some() {
                        by_k(&cache.zom)
                    } else {
                        zero
                    };
                    let duj = if opts.energy { ui - by_b(&p.u) } else { zero };
                    let r2 = dx * dx + dy * dy + dz * dz;
                    let r = r2.sqrt();
                    let rinv = zero.lt(r2).select(1.0 / r, zero);
                    let (rx, ry, rz) = (dx * rinv, dy * rinv, dz * rinv);
                    let fa = r2
                        .lt(F4::splat(support2_i))
                        .select(cnorm_h4_i * K::df4(r * hi1), zero);
                    let fb = r2
                        .lt(support2_j)
                        .select(K::CNORM * hj1 * hj1 * hj1 * hj1 * K::df4(r * hj1), zero);
                    let projv = dvx * rx + dvy * ry + dvz * rz;
                    // the jump the viscosity acts on: v_ab·r̂ itself, or reconstructed
                    let pv = if RECON {
                        // the quadratic forms lane by lane from the partners' contiguous
                        // gradients (six gathers into lanes would spill)
                        let (ax_, ay_, az_) = (dx.to_array(), dy.to_array(), dz.to_array());
                        let ds: [[f64; 3]; LANES] =
                            std::array::from_fn(|l| [ax_[l], ay_[l], az_[l]]);
                        let pa = F4::from_fn(|l| quad(gai, &ds[l]));
                        let pb = F4::from_fn(|l| quad(&cache.gradv[ks[l]], &ds[l]));
                        let eta = r * F4::splat(hi1).min(hj1);
                        reconstructed_projv(projv, pa, pb, rinv, eta, eta_crit)
                    } else {
                        projv
                    };
                    // viscosity for approaching pairs only (with the reconstruction, when both
                    // jumps approach, so that the heating ½ v_sig v̂_ab·r̂ v_ab·r̂ stays ≥ 0)
                    let appr = if RECON {
                        projv.lt(zero).and(pv.lt(zero))
                    } else {
                        projv.lt(zero)
                    };
                    let vsiga = alphai * csi - beta * pv;
                    let vsigb = alphaj * csj - beta * pv;
                    let qa = appr.select(-0.5 * rhoi * vsiga * pv, zero);
                    let qb = appr.select(-0.5 * rhoj * vsigb * pv, zero);
                    du_visc -= appr.select(mb * 0.5 * vsiga * pv * projv * fa, zero);
                    let termi = (pri + qa) * orho2i * fa;
                    let termj = (prj + qb) * orho2j * fb;
                    let mut f = mb * (termi + termj);
                    if let Some(g) = opts.gravity_g {
                        // kernel softening of the pair (the tree gives plain 1/r²) and the
                        // energy-conserving softening gradient terms (Price & Monaghan 2007 eq. 35)
                        let (dfs, dph) = softening::pair_correction4(r, rinv, hi, hi1, hj, hj1);
                        f += g * mb * (dfs + 0.5 * (zomi * fa + zomj * fb));
                        dpot += g * mb * dph;
                    }
                    ax -= f * rx;
                    ay -= f * ry;
                    az -= f * rz;
                    let vsig_dt = F4::splat(csi).max(csj) + beta * (-projv).max(zero);
                    vsmax = vsmax.max(vsig_dt);
                    if opts.energy {
                        du_pdv += mb * projv * fa;
                        if opts.alphau > 0.0 {
                            let vsigu = if opts.cond_vsig_velocity {
                                projv.max(-projv)
                            } else {
                                let dp = pri - prj;
                                (dp.max(-dp) * 2.0 / (rhoi + rhoj)).sqrt()
                            };
                            du_cond += mb * vsigu * duj * 0.5 * (fa * orhoi + fb * orhoj);
                        }
                    }
                }
                let a = [ax.sum(), ay.sum(), az.sum()];
                let (du_pdv, du_visc, du_cond, dpot) =
                    (du_pdv.sum(), du_visc.sum(), du_cond.sum(), dpot.sum());
                let vsigmax = vsmax.to_array().iter().fold(csi, |m, &v| m.max(v));
                unsafe {
                    oacc.set(i, V3::new(a[0], a[1], a[2]));
                    if opts.energy {
                        let du = pro2i * du_pdv + du_visc / (omi * rhoi) + opts.alphau * du_cond;
                        odu.set(i, du);
                    }
                    ovs.set(i, vsigmax);
                    if opts.gravity_g.is_some() {
                        odpot.set(i, dpot);
                    }
                }
            }
            if let Some(bins) = &fin.bins
                && !cache.flagged.is_empty()
            {
                let mut all = bins.flagged.lock().unwrap_or_else(|e| e.into_inner());
                all.append(&mut cache.flagged);
            }
        });
}
