//! Sink creation (Bate et al. 1995 §2.2.2; Phantom's `ptmass_create`, Price et al. 2018 §2.8.4).
//! A gas particle becomes a sink when all of these hold, checked cheapest first:
//! ρ > ρ_crit; h < h_acc/2; ∇·v ≤ 0; no sink within r_crit; every particle within h_acc is live
//! gas; it is at a local minimum of the potential (among its kernel neighbours); and the clump of
//! particles within h_acc has α = E_therm/|E_grav| ≤ ½, α + β ≤ 1 (β = E_rot/|E_grav|) and
//! negative total energy. The sink takes the clump's mass, momentum and angular momentum (the
//! internal part as spin); its particles are marked accreted.

use super::SinkParams;
use crate::gravity::softening;
use crate::particles::{Particles, Sink, V3};
use crate::tree::Tree;
use crate::tree::query::candidates;

/// What the creation test needs from the last derivative evaluation.
pub struct CreateIn<'a> {
    pub rho: &'a [f64],
    pub divv: &'a [f64],
    /// Gravitational potential per unit mass (self-gravity plus sinks).
    pub phi: &'a [f64],
    pub pressure: &'a [f64],
    /// Specific internal energy when the run evolves it (adiabatic), else thermal energy per
    /// unit mass is 3/2 P/ρ.
    pub u: Option<&'a [f64]>,
}

impl CreateIn<'_> {
    /// Thermal energy per unit mass of particle j.
    #[inline]
    pub fn utherm(&self, j: usize) -> f64 {
        match self.u {
            Some(u) => u[j],
            None => 1.5 * self.pressure[j] / self.rho[j],
        }
    }
}

/// The check a candidate failed, for the debug log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fail {
    Density,
    SmoothingLength,
    Divergence,
    NearSink,
    Neighbours,
    NotPotentialMinimum,
    Thermal,
    ThermalPlusRotation,
    Unbound,
}

impl Fail {
    pub fn describe(self) -> &'static str {
        match self {
            Fail::Density => "rho <= rho_crit",
            Fail::SmoothingLength => "h >= h_acc/2",
            Fail::Divergence => "div v > 0",
            Fail::NearSink => "an existing sink is within r_crit",
            Fail::Neighbours => "a particle within h_acc is not live gas",
            Fail::NotPotentialMinimum => "not at a local potential minimum",
            Fail::Thermal => "alpha = E_therm/|E_grav| > 1/2",
            Fail::ThermalPlusRotation => "alpha + beta > 1",
            Fail::Unbound => "clump total energy >= 0",
        }
    }
}

/// Energies of a clump about its centre of mass.
#[derive(Clone, Copy, Debug, Default)]
pub struct ClumpEnergies {
    pub ekin: f64,
    pub erot: f64,
    pub etherm: f64,
    pub egrav: f64,
}

/// Kinetic (about the centre of mass), rotational (tangential part of it), thermal and
/// softened gravitational energy of the particles `idx`.
pub fn clump_energies(p: &Particles, idx: &[u32], d: &CreateIn<'_>, g: f64) -> ClumpEnergies {
    let mut m = 0.0;
    let mut xc = V3::zeros();
    let mut vc = V3::zeros();
    for &j in idx {
        let j = j as usize;
        let mj = p.mass(j);
        m += mj;
        xc += p.pos[j] * mj;
        vc += p.vel[j] * mj;
    }
    xc /= m;
    vc /= m;
    let mut e = ClumpEnergies::default();
    for (a, &j) in idx.iter().enumerate() {
        let j = j as usize;
        let mj = p.mass(j);
        let dx = p.pos[j] - xc;
        let dv = p.vel[j] - vc;
        e.ekin += 0.5 * mj * dv.norm_squared();
        let r2 = dx.norm_squared();
        if r2 > 0.0 {
            e.erot += 0.5 * mj * dx.cross(&dv).norm_squared() / r2;
        }
        e.etherm += mj * d.utherm(j);
        for &k in &idx[a + 1..] {
            let k = k as usize;
            let r = (p.pos[k] - p.pos[j]).norm();
            let phi = 0.5 * (softening::potential(r, p.h[j]) + softening::potential(r, p.h[k]));
            e.egrav += g * mj * p.mass(k) * phi;
        }
    }
    e
}

/// Test particle `i`; on success return the clump (particles within h_acc, `i` included).
#[allow(clippy::too_many_arguments)]
pub fn test_candidate(
    p: &Particles,
    i: usize,
    d: &CreateIn<'_>,
    sinks: &[Sink],
    tree: &Tree,
    dom: &crate::boundary::Domain,
    g: f64,
    sp: &SinkParams,
) -> Result<Vec<u32>, Fail> {
    if d.rho[i] <= sp.rho_crit {
        return Err(Fail::Density);
    }
    if p.h[i] >= 0.5 * sp.h_acc {
        return Err(Fail::SmoothingLength);
    }
    if d.divv[i] > 0.0 {
        return Err(Fail::Divergence);
    }
    if sinks
        .iter()
        .any(|s| (s.pos - p.pos[i]).norm_squared() < sp.r_crit * sp.r_crit)
    {
        return Err(Fail::NearSink);
    }
    let c = [p.pos[i][0], p.pos[i][1], p.pos[i][2]];
    let (mut stack, mut cand) = (Vec::new(), Vec::new());
    candidates(
        tree, dom, &c, &[0.0; 3], sp.h_acc, 0.0, &mut stack, &mut cand,
    );
    let mut clump = Vec::new();
    let h2 = 4.0 * p.h[i] * p.h[i];
    for &j in &cand {
        let ju = j as usize;
        let r2 = (p.pos[ju] - p.pos[i]).norm_squared();
        if r2 >= sp.h_acc * sp.h_acc || p.h[ju] <= 0.0 {
            continue; // outside, or already accreted
        }
        if !p.is_active(ju) {
            return Err(Fail::Neighbours);
        }
        if r2 < h2 && d.phi[ju] < d.phi[i] {
            return Err(Fail::NotPotentialMinimum);
        }
        clump.push(j);
    }
    let e = clump_energies(p, &clump, d, g);
    let eg = e.egrav.abs();
    let alpha = e.etherm / eg;
    let beta = e.erot / eg;
    if alpha > 0.5 {
        return Err(Fail::Thermal);
    }
    if alpha + beta > 1.0 {
        return Err(Fail::ThermalPlusRotation);
    }
    if e.ekin + e.etherm + e.egrav >= 0.0 {
        return Err(Fail::Unbound);
    }
    Ok(clump)
}

/// Try the live gas particles denser than ρ_crit, densest first, and turn the first that passes
/// into a sink. Returns the new sink's index.
#[allow(clippy::too_many_arguments)]
pub fn create(
    p: &mut Particles,
    d: &CreateIn<'_>,
    sinks: &mut Vec<Sink>,
    tree: &Tree,
    dom: &crate::boundary::Domain,
    g: f64,
    sp: &SinkParams,
    time: f64,
) -> Option<usize> {
    let mut cand: Vec<usize> = (0..p.len())
        .filter(|&i| p.is_active(i) && d.rho[i] > sp.rho_crit)
        .collect();
    cand.sort_by(|&a, &b| d.rho[b].total_cmp(&d.rho[a]).then(a.cmp(&b)));
    for &i in &cand {
        match test_candidate(p, i, d, sinks, tree, dom, g, sp) {
            Ok(clump) => {
                let mut s = Sink {
                    h_acc: sp.h_acc,
                    h_soft: sp.h_soft_sinkgas,
                    tbirth: time,
                    tlast: time,
                    ..Default::default()
                };
                let mut l = V3::zeros();
                for &j in &clump {
                    let j = j as usize;
                    let m = p.mass(j);
                    s.mass += m;
                    s.pos += p.pos[j] * m;
                    s.vel += p.vel[j] * m;
                    l += p.pos[j].cross(&p.vel[j]) * m;
                    p.h[j] = -p.h[j].abs();
                }
                s.pos /= s.mass;
                s.vel /= s.mass;
                s.spin = l - s.pos.cross(&s.vel) * s.mass;
                s.maccreted = s.mass;
                if sp.debug {
                    eprintln!(
                        "sink {} created at t = {time:.6e} from particle {} and {} neighbours: mass {:.4e}",
                        sinks.len() + 1,
                        p.iorig[i],
                        clump.len() - 1,
                        s.mass
                    );
                }
                sinks.push(s);
                return Some(sinks.len() - 1);
            }
            Err(f) => {
                if sp.debug {
                    eprintln!(
                        "sink candidate particle {} at t = {time:.6e} (rho = {:.3e}): fails '{}'",
                        p.iorig[i],
                        d.rho[i],
                        f.describe()
                    );
                }
            }
        }
    }
    None
}
