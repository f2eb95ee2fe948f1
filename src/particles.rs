//! Gas particles as structure-of-arrays, and sink particles as a small array of structs.
//!
//! Primary (evolved) quantities are stored here; per-step derived quantities (ρ, Ω, P, c_s,
//! accelerations) live in [`Derived`]. Arrays for physics that is off are left empty.

use nalgebra::Vector3;

pub type V3 = Vector3<f64>;

/// Phantom particle types (phantom-formats.md §2).
pub const IGAS: u8 = 1;

/// [`Particles::is_live_gas`] from a particle's type and h (for loops over sliced arrays).
#[inline(always)]
pub fn live_gas(itype: u8, h: f64) -> bool {
    itype == IGAS && h > 0.0
}
pub const IBOUNDARY: u8 = 3;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    pub pos: Vec<V3>,
    pub vel: Vec<V3>,
    /// Smoothing length; negative = accreted (Phantom's convention).
    pub h: Vec<f64>,
    /// Specific internal energy (adiabatic runs only, else empty).
    pub u: Vec<f64>,
    /// Per-particle artificial-viscosity parameter.
    pub alpha: Vec<f64>,
    /// Phantom particle type (1 gas, 3 fixed boundary).
    pub itype: Vec<u8>,
    /// Original particle ID (1-based), follows the particle through reordering.
    pub iorig: Vec<i64>,
    /// Mass of each Phantom type (all particles of a type share it).
    pub massoftype: [f64; 8],
}

impl Particles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
    #[inline]
    pub fn mass(&self, i: usize) -> f64 {
        self.massoftype[(self.itype[i].max(1) - 1) as usize]
    }
    pub fn push(&mut self, pos: V3, vel: V3, h: f64, itype: u8) {
        self.pos.push(pos);
        self.vel.push(vel);
        self.h.push(h);
        self.itype.push(itype);
        self.alpha.push(0.0);
        self.iorig.push(self.iorig.len() as i64 + 1);
    }
    pub fn count_of_type(&self, t: u8) -> usize {
        self.itype.iter().filter(|&&x| x == t).count()
    }
    /// Live gas: a gas particle not accreted, the particles that move (boundary particles are
    /// fixed). Not "active", which with individual timesteps means "on this substep".
    #[inline]
    pub fn is_live_gas(&self, i: usize) -> bool {
        live_gas(self.itype[i], self.h[i])
    }
    /// Not accreted (gas or a fixed boundary particle): what Phantom's `.ev` totals count.
    #[inline]
    pub fn is_alive(&self, i: usize) -> bool {
        self.h[i] > 0.0
    }
    /// Apply a permutation: new index k holds old particle `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        permute_vec(&mut self.pos, order);
        permute_vec(&mut self.vel, order);
        permute_vec(&mut self.h, order);
        permute_vec(&mut self.u, order);
        permute_vec(&mut self.alpha, order);
        permute_vec(&mut self.itype, order);
        permute_vec(&mut self.iorig, order);
    }
}

/// `v[k] ← v[order[k]]` (one gather; empty arrays are left alone).
fn permute_vec<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
    if v.is_empty() {
        return;
    }
    debug_assert_eq!(v.len(), order.len());
    *v = order.iter().map(|&k| v[k as usize]).collect();
}

/// A sink particle (Phantom's xyzmh_ptmass + vxyz_ptmass), code units.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sink {
    pub pos: V3,
    pub vel: V3,
    pub mass: f64,
    /// Accretion radius h_acc.
    pub h_acc: f64,
    pub h_soft: f64,
    pub maccreted: f64,
    pub spin: V3,
    pub tlast: f64,
    pub mdotav: f64,
    pub mprev: f64,
    pub tbirth: f64,
    /// The other Phantom sink properties, kept so that a Phantom dump round-trips.
    pub extra: Vec<(String, f64)>,
}
