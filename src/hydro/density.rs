//! Density and smoothing length by the grad-h iteration — physics.md "Density and smoothing
//! length"; Price (2012) eqs. 10–13, Price et al. (2018) §2.1.
//!
//! ρ_a = Σ_b m_b W(r_ab, h_a) with h_a = h_fact (m_a/ρ_a)^{1/3}: Newton–Raphson on
//! g(h) = ρ_sum(h) − m (h_fact/h)³ to |Δh|/h < tolh, bisection when Newton fails. Then
//! Ω_a = 1 + h_a/(3ρ_a) Σ_b m_b ∂W_ab/∂h_a, ∇·v_a and ∇×v_a (Price 2012 eqs. 28–29), and
//! when asked the linearly exact velocity gradient the viscosity's reconstruction uses and
//! the viscosity switch's source ξ max(−d(∇·v)/dt, 0), with d(∇·v)/dt from ∇·a and the
//! velocity gradient as Phantom computes it (physics.md "Artificial viscosity and the switch").
//!
//! Work is per tree leaf: one candidate search with a radius enlarged by [`ENLARGE`] over the
//! leaf's largest h, so that h may grow during the iteration without a second walk. Each
//! particle then gathers the candidates within `NEAR_ENLARGE` × its kernel support R h (R = 2
//! for the cubic kernel, 3 for the quintic; select.rs) and
//! iterates on those, summing four partners at a time in lanes. The loops are generic over the
//! kernel.

use super::leaf::{LeafCandidates, Payload};
use super::select::{self, grow};
use crate::boundary::Domain;
use crate::error::{Error, Result};
use crate::gravity::softening;
use crate::kernel::{Kernel, KernelKind};
use crate::lanes::{F4, LANES};
use crate::parallel::DisjointSlice;
use crate::particles::{Particles, V3};
use crate::tree::active::{leaf_box, leaves, wants, wants_node};
use crate::tree::{ActiveSet, Tree};
use nalgebra::Matrix3;
use rayon::prelude::*;

/// Search radius of a leaf's candidate list, in units of 2 h_max of the leaf: the same
/// margin as one particle's gather ([`NEAR_ENLARGE`]), so that while no h in the leaf grows
/// past the leaf's starting h_max every gather is whole (the same partners, in the same order,
/// as from any larger list) and a larger list would only be swept for nothing (1.2 until
/// 2026-12: 2.5% of a Sedov run's time, results bit-identical).
pub const ENLARGE: f64 = NEAR_ENLARGE;
/// Radius of one particle's gathered neighbours, in units of its 2h (h may grow this much
/// during the iteration before they are gathered again).
const NEAR_ENLARGE: f64 = 1.1;
const MAX_NEWTON: usize = 30;

/// What the density pass is asked to do.
#[derive(Clone, Copy)]
pub struct DensityIn<'a> {
    pub kernel: KernelKind,
    pub hfact: f64,
    pub tolh: f64,
    /// Self-gravity: compute ζ.
    pub gravity: bool,
    /// Compute [`DensityOut::gradv`] (the viscosity's velocity reconstruction needs it).
    pub gradv: bool,
    /// The viscosity switch's source, from the accelerations of the last force pass (None:
    /// the switch is off).
    pub switch: Option<SwitchIn<'a>>,
    /// Only these particles (individual timesteps; None: all). The others' outputs are left
    /// as they are.
    pub active: Option<&'a ActiveSet>,
}

/// The accelerations the switch's ∇·a is taken of: the SPH forces with self-gravity (Phantom's
/// fxyzu) plus the sinks' pull (fext). An empty slice counts as zero (the first call of a run,
/// as Phantom's, which zeroes fxyzu before it).
#[derive(Clone, Copy)]
pub struct SwitchIn<'a> {
    pub acc: &'a [V3],
    pub ext: &'a [V3],
}

impl SwitchIn<'_> {
    /// Particle b's total acceleration.
    #[inline(always)]
    fn at(&self, b: usize) -> [f64; 3] {
        let mut a = [0.0; 3];
        for src in [self.acc, self.ext] {
            if let Some(x) = src.get(b) {
                a = [a[0] + x[0], a[1] + x[1], a[2] + x[2]];
            }
        }
        a
    }
}

impl<'a> DensityIn<'a> {
    /// The pass with the cubic kernel and nothing optional (tests, benches).
    pub fn plain(hfact: f64, tolh: f64) -> DensityIn<'a> {
        DensityIn {
            kernel: KernelKind::Cubic,
            hfact,
            tolh,
            gravity: false,
            gradv: false,
            switch: None,
            active: None,
        }
    }
}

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
    /// Symmetric part of the velocity gradient, linearly exact (xx, yy, zz, xy, xz, yz);
    /// empty unless [`DensityIn::gradv`].
    pub gradv: Vec<[f64; 6]>,
    /// The switch's source A = ξ max(−d(∇·v)/dt, 0) (Cullen & Dehnen 2010 eq. 13; Price et
    /// al. 2018 eq. 46); empty unless [`DensityIn::switch`].
    pub switch_src: Vec<f64>,
    /// The radius of each particle's own neighbour search, beyond its leaf's list (0: the
    /// list served): written only when sized to the particles (by a distributed run, which
    /// checks that its halo held every search).
    pub searched: Vec<f64>,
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
    /// The arrays only some runs fill: ζ with self-gravity, the velocity gradient and the
    /// switch's source when asked.
    fn resize_optional(&mut self, n: usize, din: &DensityIn<'_>) {
        fn keep<T: Clone>(v: &mut Vec<T>, on: bool, n: usize, zero: T) {
            if on {
                v.resize(n, zero);
            } else {
                v.clear();
            }
        }
        keep(&mut self.zeta, din.gravity, n, 0.0);
        keep(&mut self.gradv, din.gradv, n, [0.0; 6]);
        keep(&mut self.switch_src, din.switch.is_some(), n, 0.0);
    }
}

/// One leaf's (or one particle's own) candidates ([`LeafCandidates`]) with what the density
/// sums read of them: velocities, masses and, for the switch, accelerations.
#[derive(Default)]
struct Cache {
    cand: LeafCandidates,
    v: Vec<[f64; 3]>,
    m: Vec<f64>,
    /// Accelerations (filled only for the switch).
    a: Vec<[f64; 3]>,
}

impl Cache {
    #[allow(clippy::too_many_arguments)]
    fn fill(
        &mut self,
        p: &Particles,
        dom: &Domain,
        tree: &Tree,
        c: &[f64; 3],
        hw: &[f64; 3],
        radius: f64,
        acc: Option<&SwitchIn<'_>>,
    ) {
        let mut pl = Gathered {
            p,
            acc,
            v: &mut self.v,
            m: &mut self.m,
            a: &mut self.a,
        };
        self.cand
            .fill_with::<false>(p, dom, tree, c, hw, radius, 0.0, &mut pl);
    }
}

/// The density pass's [`Payload`]: velocity, mass and (the switch) acceleration.
struct Gathered<'a, 'p> {
    p: &'p Particles,
    acc: Option<&'p SwitchIn<'p>>,
    v: &'a mut Vec<[f64; 3]>,
    m: &'a mut Vec<f64>,
    a: &'a mut Vec<[f64; 3]>,
}

impl Payload for Gathered<'_, '_> {
    #[inline(always)]
    fn gather(&mut self, kept: &[u32]) {
        let n = kept.len();
        grow(self.v, n);
        grow(self.m, n);
        let (v, m) = (&mut self.v[..n], &mut self.m[..n]);
        let p = self.p;
        for (j, &b) in kept.iter().enumerate() {
            let b = b as usize;
            let vb = &p.vel[b];
            (v[j], m[j]) = ([vb[0], vb[1], vb[2]], p.mass(b));
        }
        if let Some(acc) = self.acc {
            grow(self.a, n);
            let a = &mut self.a[..n];
            for (j, &b) in kept.iter().enumerate() {
                a[j] = acc.at(b as usize);
            }
        }
    }
}

/// One particle's candidates within `radius` of it, picked from a leaf's (or its own) cache:
/// separations x_a − x_b (folded), velocities and masses, in the cache's order, as
/// structure-of-arrays padded to a multiple of [`LANES`] with massless partners far outside
/// any kernel.
#[derive(Default)]
struct Near {
    /// The radius gathered for (0: nothing yet).
    radius: f64,
    r2: Vec<f64>,
    sel: Vec<u32>,
    dx: Vec<f64>,
    dy: Vec<f64>,
    dz: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    vz: Vec<f64>,
    m: Vec<f64>,
    /// Accelerations (the switch only; a padding partner's are 0).
    ax: Vec<f64>,
    ay: Vec<f64>,
    az: Vec<f64>,
    /// m_b f'(q)/q at the accepted h (0 outside the kernel), from [`tau_sums`] for
    /// [`grad_sums`].
    w: Vec<f64>,
    /// Entries held, padding included (the arrays are only grown).
    len: usize,
}

/// The separation of a padding partner: r² = 10³⁰⁰, outside every kernel, still finite.
const FAR_PAD: f64 = 1e150;

impl Near {
    /// That every gathered array read in lanes (with the accelerations if `acc`, and the
    /// weights) holds `len` entries, a multiple of [`LANES`]: the unchecked [`load`]s rely on it.
    #[inline]
    fn holds(&self, acc: bool) {
        assert!(
            self.len.is_multiple_of(LANES)
                && [
                    &self.dx, &self.dy, &self.dz, &self.vx, &self.vy, &self.vz, &self.m
                ]
                .iter()
                .all(|a| a.len() >= self.len)
                && self.w.len() >= self.len
                && (!acc
                    || [&self.ax, &self.ay, &self.az]
                        .iter()
                        .all(|a| a.len() >= self.len)),
            "density sums: a gathered array shorter than the gathered count"
        );
    }
    fn gather(&mut self, xi: &[f64; 3], cache: &Cache, radius: f64, acc: bool) {
        let c = &cache.cand;
        let n = c.len;
        select::distances2(
            xi,
            (&c.x[..n], &c.y[..n], &c.z[..n]),
            c.fold.as_ref(),
            &mut self.r2,
        );
        let m = select::within(&self.r2, radius * radius, &mut self.sel);
        let padded = m.div_ceil(LANES) * LANES;
        for a in [
            &mut self.dx,
            &mut self.dy,
            &mut self.dz,
            &mut self.vx,
            &mut self.vy,
            &mut self.vz,
            &mut self.m,
        ] {
            grow(a, padded);
        }
        {
            // the arrays as slices of their own, so that no store through one makes the
            // compiler load another's pointer again
            let (dx, dy, dz) = (
                &mut self.dx[..padded],
                &mut self.dy[..padded],
                &mut self.dz[..padded],
            );
            let (vx, vy, vz, mm) = (
                &mut self.vx[..padded],
                &mut self.vy[..padded],
                &mut self.vz[..padded],
                &mut self.m[..padded],
            );
            let (cx, cy, cz) = (&c.x[..n], &c.y[..n], &c.z[..n]);
            let (cvel, cm) = (&cache.v[..n], &cache.m[..n]);
            for (j, &k) in self.sel[..m].iter().enumerate() {
                let k = k as usize;
                // SAFETY: k < n (select::within returns indices of its input, of length n),
                // and j < m ≤ padded, the slices' lengths
                unsafe {
                    let mut d = [
                        xi[0] - cx.get_unchecked(k),
                        xi[1] - cy.get_unchecked(k),
                        xi[2] - cz.get_unchecked(k),
                    ];
                    if let Some(l) = &c.fold {
                        crate::boundary::fold(&mut d, l);
                    }
                    let v = cvel.get_unchecked(k);
                    *dx.get_unchecked_mut(j) = d[0];
                    *dy.get_unchecked_mut(j) = d[1];
                    *dz.get_unchecked_mut(j) = d[2];
                    *vx.get_unchecked_mut(j) = v[0];
                    *vy.get_unchecked_mut(j) = v[1];
                    *vz.get_unchecked_mut(j) = v[2];
                    *mm.get_unchecked_mut(j) = *cm.get_unchecked(k);
                }
            }
            for j in m..padded {
                (dx[j], dy[j], dz[j]) = (FAR_PAD, 0.0, 0.0);
                (vx[j], vy[j], vz[j], mm[j]) = (0.0, 0.0, 0.0, 0.0);
            }
        }
        if acc {
            for a in [&mut self.ax, &mut self.ay, &mut self.az] {
                grow(a, padded);
            }
            let (ax, ay, az) = (
                &mut self.ax[..padded],
                &mut self.ay[..padded],
                &mut self.az[..padded],
            );
            let ca = &cache.a[..n];
            for (j, &k) in self.sel[..m].iter().enumerate() {
                let a = ca[k as usize];
                (ax[j], ay[j], az[j]) = (a[0], a[1], a[2]);
            }
            for j in m..padded {
                (ax[j], ay[j], az[j]) = (0.0, 0.0, 0.0);
            }
        }
        self.len = padded;
        self.radius = radius;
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

/// The kernel sums over the gathered partners, [`LANES`] at a time: partner j goes to lane
/// j mod LANES, every lane computes the same terms (a partner outside the kernel or a padding
/// one adds zeros), and the lanes are added in a fixed order at the end — so the loop
/// vectorises, and the result is the same for any thread count.
#[inline]
fn sums<K: Kernel>(vi: &[f64; 3], h: f64, c: &Near, grav: bool) -> Sums {
    let hi1 = 1.0 / h;
    let hi21 = hi1 * hi1;
    let support2 = K::RADKERN2 * h * h;
    type Acc = [f64; LANES];
    let (mut rho, mut drhodh, mut dphidh, mut div): (Acc, Acc, Acc, Acc) = Default::default();
    let mut curl: [Acc; 3] = Default::default();
    let mut nn = [0u32; LANES];
    fn chunks(a: &[f64]) -> std::slice::ChunksExact<'_, f64> {
        a.chunks_exact(LANES)
    }
    let n = c.len;
    for (((dx, dy), (dz, vx)), ((vy, vz), m)) in chunks(&c.dx[..n])
        .zip(chunks(&c.dy[..n]))
        .zip(chunks(&c.dz[..n]).zip(chunks(&c.vx[..n])))
        .zip(
            chunks(&c.vy[..n])
                .zip(chunks(&c.vz[..n]))
                .zip(chunks(&c.m[..n])),
        )
    {
        for l in 0..LANES {
            let (dx, dy, dz) = (dx[l], dy[l], dz[l]);
            let r2 = dx * dx + dy * dy + dz * dz;
            let inside = r2 < support2;
            // q is 0 outside (whatever r², e.g. a padding partner's, the products stay finite)
            let q = if inside { (r2 * hi21).sqrt() } else { 0.0 };
            let (f, df) = if inside { K::f_and_df(q) } else { (0.0, 0.0) };
            let m = m[l];
            rho[l] += m * f;
            drhodh[l] -= m * (3.0 * f + q * df);
            nn[l] += inside as u32;
            if grav {
                // ∂φ/∂h = −[ψ(q) + q ψ'(q)]/h² (0 beyond q = 2); the 1/h² is applied below
                let g = if inside {
                    softening::psi_plus_q_dpsi(q)
                } else {
                    0.0
                };
                dphidh[l] -= m * g;
            }
            // (v_ab · r̂) F with r̂ = dx/r and F = df/h⁴: fold 1/r = 1/(q h); × 1/h⁵ later
            // (the particle itself, at q = 0, has no direction and adds nothing)
            let fr = if inside && r2 > 0.0 { m * df / q } else { 0.0 };
            let dvx = vi[0] - vx[l];
            let dvy = vi[1] - vy[l];
            let dvz = vi[2] - vz[l];
            div[l] += fr * (dvx * dx + dvy * dy + dvz * dz);
            curl[0][l] += fr * (dvy * dz - dvz * dy);
            curl[1][l] += fr * (dvz * dx - dvx * dz);
            curl[2][l] += fr * (dvx * dy - dvy * dx);
        }
    }
    let total = |a: Acc| F4::new(a).sum();
    let h3 = h * h * h;
    let g = K::CNORM / (h3 * h * h);
    Sums {
        rho: total(rho) * (K::CNORM / h3),
        drhodh: total(drhodh) * (K::CNORM / (h3 * h)),
        divsum: total(div) * g,
        curlsum: [total(curl[0]) * g, total(curl[1]) * g, total(curl[2]) * g],
        dphidh: total(dphidh) / (h * h),
        n: nn.iter().sum(),
    }
}

/// The kernel's position moment at h, τ_ij = Σ_b m_b (x_a − x_b)_i (x_a − x_b)_j f'(q)/q over
/// the gathered partners, LANES at a time in lanes (a padding partner is outside every
/// kernel, the particle itself has no direction). Its inverse makes gradients exact for
/// linear fields (Price 2012 eq. 81; Rosswog 2020, MAGMA2, eq. 18).
/// The weights m_b f'(q)/q go to `c.w` for [`grad_sums`].
fn tau_sums<K: Kernel>(h: f64, c: &mut Near) -> Matrix3<f64> {
    let hi21 = F4::splat(1.0 / (h * h));
    let support2 = F4::splat(K::RADKERN2 * h * h);
    let zero = F4::default();
    let mut ts = [zero; 6];
    grow(&mut c.w, c.len);
    c.holds(false);
    for j in (0..c.len).step_by(LANES) {
        let d = [load(&c.dx, j), load(&c.dy, j), load(&c.dz, j)];
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let q = (r2 * hi21).sqrt();
        let w = r2
            .lt(support2)
            .and(zero.lt(r2))
            .select(load(&c.m, j) * K::df4(q) / q, zero);
        let wa = w.to_array();
        c.w[j..j + LANES].copy_from_slice(&wa);
        ts[0] += w * d[0] * d[0];
        ts[1] += w * d[1] * d[1];
        ts[2] += w * d[2] * d[2];
        ts[3] += w * d[0] * d[1];
        ts[4] += w * d[0] * d[2];
        ts[5] += w * d[1] * d[2];
    }
    let [txx, tyy, tzz, txy, txz, tyz] = ts.map(F4::sum);
    Matrix3::new(txx, txy, txz, txy, tyy, tyz, txz, tyz, tzz)
}

/// Lanes j … j + 3 of a gathered array, unchecked: the callers check once that every array
/// they read holds the gathered length, a multiple of [`LANES`] ([`Near::holds`]).
#[inline(always)]
fn load(a: &[f64], j: usize) -> F4 {
    debug_assert!(j + LANES <= a.len());
    // SAFETY: j + LANES ≤ a.len(), checked by the caller for the whole loop
    F4::new(unsafe { *(a.as_ptr().add(j) as *const [f64; LANES]) })
}

/// τ⁻¹, unless τ is nearly singular (partners close to one plane or line).
fn tau_inverse(t: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let scale = t.trace().abs();
    let det_ok = t.determinant().abs() > 1e-6 * scale * scale * scale;
    t.try_inverse().filter(|_| det_ok)
}

/// With the symmetric M = τ⁻¹ (or the identity): the velocity gradient
/// G_ij = Σ_b m_b (v_a − v_b)_i (M (x_a − x_b))_j f'(q)/q and, when `ACC`, the trace of the
/// acceleration's, Σ_b m_b (a_a − a_b)·M(x_a − x_b) f'(q)/q. With M = τ⁻¹ these are V τ⁻¹ and
/// tr(A τ⁻¹), exact for linear fields; with the identity, the raw sums of the standard SPH
/// estimates. Folding M into the separation first keeps the sums at ten lanes (no spills).
fn grad_sums<const ACC: bool>(
    vi: &[f64; 3],
    ai: &[f64; 3],
    c: &Near,
    mm: &Matrix3<f64>,
) -> (Matrix3<f64>, f64) {
    let zero = F4::default();
    let mut gs = [zero; 9];
    let mut da_sum = zero;
    let mk: [[F4; 3]; 3] = std::array::from_fn(|a| std::array::from_fn(|b| F4::splat(mm[(a, b)])));
    let m = |a: usize, b: usize| mk[a][b];
    c.holds(ACC);
    for j in (0..c.len).step_by(LANES) {
        let d = [load(&c.dx, j), load(&c.dy, j), load(&c.dz, j)];
        let w = load(&c.w, j);
        let md: [F4; 3] =
            std::array::from_fn(|a| w * (m(a, 0) * d[0] + m(a, 1) * d[1] + m(a, 2) * d[2]));
        let dv = [
            F4::splat(vi[0]) - load(&c.vx, j),
            F4::splat(vi[1]) - load(&c.vy, j),
            F4::splat(vi[2]) - load(&c.vz, j),
        ];
        for a in 0..3 {
            for b in 0..3 {
                gs[3 * a + b] += dv[a] * md[b];
            }
        }
        if ACC {
            da_sum += (F4::splat(ai[0]) - load(&c.ax, j)) * md[0]
                + (F4::splat(ai[1]) - load(&c.ay, j)) * md[1]
                + (F4::splat(ai[2]) - load(&c.az, j)) * md[2];
        }
    }
    (Matrix3::from_fn(|a, b| gs[3 * a + b].sum()), da_sum.sum())
}

/// The symmetric part of a gradient G as (xx, yy, zz, xy, xz, yz).
fn sym(g: &Matrix3<f64>) -> [f64; 6] {
    [
        g[(0, 0)],
        g[(1, 1)],
        g[(2, 2)],
        0.5 * (g[(0, 1)] + g[(1, 0)]),
        0.5 * (g[(0, 2)] + g[(2, 0)]),
        0.5 * (g[(1, 2)] + g[(2, 1)]),
    ]
}

/// The switch's source ξ max(−d(∇·v)/dt, 0) as Phantom computes it (physics.md "Artificial
/// viscosity and the switch"; Price et al. 2018 eqs. 45–47) from the velocity gradient G and
/// ∇·a: d(∇·v)/dt = ∇·a − Σ_ij (∂_i v_j)(∂_j v_i), and
/// ξ = max(−∇·v, 0)² / (max(−∇·v, 0)² + |∇×v|²) from the same G (1 where both vanish).
fn switch_source(g: &Matrix3<f64>, diva: f64) -> f64 {
    let ddivvdt = diva - (g * g).trace();
    let conv = (-g.trace()).max(0.0);
    let curl2 = (g[(2, 1)] - g[(1, 2)]).powi(2)
        + (g[(0, 2)] - g[(2, 0)]).powi(2)
        + (g[(1, 0)] - g[(0, 1)]).powi(2);
    let fac = conv * conv;
    let xi = if fac + curl2 > f64::EPSILON {
        fac / (fac + curl2)
    } else {
        1.0
    };
    xi * (-ddivvdt).max(0.0)
}

/// Solve h–ρ for every live particle; `p.h` is the starting guess. Results go to `out`.
pub fn density(
    p: &Particles,
    tree: &Tree,
    dom: &Domain,
    din: &DensityIn<'_>,
    out: &mut DensityOut,
) -> Result<()> {
    let (grad, acc) = (din.gradv || din.switch.is_some(), din.switch.is_some());
    crate::with_kernel!(din.kernel, K => match (grad, acc) {
        (false, _) => density_k::<K, false, false>(p, tree, dom, din, out),
        (true, false) => density_k::<K, true, false>(p, tree, dom, din, out),
        (true, true) => density_k::<K, true, true>(p, tree, dom, din, out),
    })
}

/// The pass for one kernel; `GRAD`: the gradient sums are wanted (for the reconstruction or
/// the switch), `ACC`: with the accelerations (the switch).
fn density_k<K: Kernel, const GRAD: bool, const ACC: bool>(
    p: &Particles,
    tree: &Tree,
    dom: &Domain,
    din: &DensityIn<'_>,
    out: &mut DensityOut,
) -> Result<()> {
    let (hfact, tolh, grav) = (din.hfact, din.tolh, din.gravity);
    let n = p.len();
    out.resize(n);
    out.resize_optional(n, din);
    let oh = DisjointSlice::new(&mut out.h);
    let orho = DisjointSlice::new(&mut out.rho);
    let oom = DisjointSlice::new(&mut out.omega);
    let odiv = DisjointSlice::new(&mut out.divv);
    let ocurl = DisjointSlice::new(&mut out.curlv);
    let onn = DisjointSlice::new(&mut out.nneigh);
    let ozeta = DisjointSlice::new(&mut out.zeta);
    let want_gradv = din.gradv;
    let ogradv = DisjointSlice::new(&mut out.gradv);
    let osrc = DisjointSlice::new(&mut out.switch_src);
    let want_searched = out.searched.len() == p.len();
    let osearched = DisjointSlice::new(&mut out.searched);
    let acc = din.switch.as_ref();
    let active = din.active;
    let failed: Option<usize> = leaves(tree, active)
        .par_iter()
        .map_init(
            || (Cache::default(), Cache::default(), Near::default()),
            |(cache, own, near), &leaf| {
                if !wants_node(active, leaf as usize) {
                    return None;
                }
                let nd = &tree.nodes[leaf as usize];
                let (c, hw, hmax) = leaf_box(active, nd, &p.pos, &p.h);
                let radius = K::RADKERN * hmax * ENLARGE;
                cache.fill(p, dom, tree, &c, &hw, radius, acc);
                let cv = V3::new(c[0], c[1], c[2]);
                for i in nd.start as usize..(nd.start + nd.count) as usize {
                    if !wants(active, i) {
                        continue;
                    }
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
                            if want_gradv {
                                ogradv.set(i, [0.0; 6]);
                            }
                            if ACC {
                                osrc.set(i, 0.0);
                            }
                        }
                        continue;
                    }
                    let d = dom.sep(&p.pos[i], &cv);
                    let xi = [d[0], d[1], d[2]];
                    let vi = [p.vel[i][0], p.vel[i][1], p.vel[i][2]];
                    let m = p.mass(i);
                    let Some((h, s, searched)) = solve_h::<K, ACC>(
                        p, dom, tree, i, &xi, &vi, m, hfact, tolh, radius, grav, cache, own, near,
                        acc,
                    ) else {
                        return Some(i);
                    };
                    if want_searched {
                        // SAFETY: particle i belongs to this leaf only
                        unsafe { osearched.set(i, searched) };
                    }
                    let rho = m * (hfact / h).powi(3);
                    let omega = 1.0 + h / (3.0 * rho) * s.drhodh;
                    let f = -1.0 / (omega * rho);
                    // `near` holds every partner within the kernel at the accepted h: the
                    // gradients exact for linear fields (τ⁻¹), or where τ is singular the
                    // standard estimates, −1/(Ωρ) × the kernel's normalisation C/h⁵ of f'/q
                    // (no reconstruction there)
                    let grads = GRAD.then(|| {
                        let ai = acc.map_or([0.0; 3], |a| a.at(i));
                        match tau_inverse(&tau_sums::<K>(h, near)) {
                            Some(ti) => (grad_sums::<ACC>(&vi, &ai, near, &ti), true),
                            None => {
                                let norm = f * K::CNORM / h.powi(5);
                                let (g, da) =
                                    grad_sums::<ACC>(&vi, &ai, near, &Matrix3::identity());
                                ((g * norm, da * norm), false)
                            }
                        }
                    });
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
                        if let Some(((g, diva), exact)) = &grads {
                            if want_gradv {
                                ogradv.set(i, if *exact { sym(g) } else { [0.0; 6] });
                            }
                            if ACC {
                                osrc.set(i, switch_source(g, *diva));
                            }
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
fn solve_h<K: Kernel, const ACC: bool>(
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
    near: &mut Near,
    acc: Option<&SwitchIn<'_>>,
) -> Option<(f64, Sums, f64)> {
    let hf3 = m * hfact * hfact * hfact;
    // the leaf cache serves while 2h fits in its radius; beyond, a search of our own
    let mut own_radius = 0.0;
    let centre = p.pos[i];
    near.radius = 0.0;
    let mut eval = |h: f64, own: &mut Cache, own_radius: &mut f64| -> Sums {
        let need = K::RADKERN * h;
        if need > near.radius {
            if need <= radius {
                near.gather(xi, cache, (need * NEAR_ENLARGE).min(radius), ACC);
            } else {
                if need > *own_radius {
                    *own_radius = need * ENLARGE;
                    let c = [centre[0], centre[1], centre[2]];
                    own.fill(p, dom, tree, &c, &[0.0; 3], *own_radius, acc);
                }
                // own cache positions are relative to the particle itself
                near.gather(&[0.0; 3], own, *own_radius, ACC);
            }
        }
        sums::<K>(vi, h, near, grav)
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
            return Some((h, s, own_radius));
        }
        h = hnew;
    }
    // bisection on g(h): g < 0 for small h (self term alone is too small), g > 0 for large h
    let mut g =
        |h: f64, own: &mut Cache, orad: &mut f64| eval(h, own, orad).rho - hf3 / (h * h * h);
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
    let s = eval(h, own, &mut own_radius);
    Some((h, s, own_radius))
}
