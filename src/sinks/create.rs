//! Sink creation as Phantom's `ptmass_create` does it (Bate et al. 1995 §2.2.2; Price et al.
//! 2018 §2.8.4; src/main/ptmass.F90 at the reference commit). One candidate per step: the
//! densest live gas particle with ρ > ρ_crit that is not within r_crit of a sink. It becomes a
//! sink when: ∇·v ≤ 0; h ≤ h_acc/2; and the clump of live gas within its kernel support R h
//! (Phantom's `hcheck = radkern*h`, not h_acc as in older versions) has α = E_therm/|E_grav| ≤ ½
//! and α + β ≤ 1 (β = E_rot/|E_grav|), the candidate is at the minimum of the potential among
//! them, and the clump's total energy is negative. Energies are those Phantom computes: kinetic
//! and rotational relative to the candidate, the rotational one as |(E_rot,x, E_rot,y,
//! E_rot,z)| of the rotation about each axis; thermal m u, or for the barotropic EOS
//! m (P/ρ)/(γ − 1) with γ of the particle's density range (1.5 P/ρ isothermal); the
//! gravitational energy of the softened pairs with each particle's self-energy. The sink takes
//! the clump (every particle within R h is inside f_acc h_acc or R h, so all are accreted): its
//! mass, centre of mass, momentum, and its internal angular momentum as spin.

use super::SinkParams;
use crate::eos::Eos;
use crate::gravity::softening;
use crate::particles::{Particles, Sink, V3};
use crate::tree::Tree;
use crate::tree::query::candidates;
use rayon::prelude::*;

/// What the creation test needs from the last derivative evaluation.
pub struct CreateIn<'a> {
    pub rho: &'a [f64],
    pub divv: &'a [f64],
    /// Self-gravity potential per unit mass (empty without self-gravity).
    pub phi: &'a [f64],
    /// The sinks' potential per unit mass (empty without sinks).
    pub phi_sinks: &'a [f64],
    pub pressure: &'a [f64],
    /// Specific internal energy when the run evolves it (adiabatic).
    pub u: Option<&'a [f64]>,
    /// The EOS, for the barotropic thermal energy.
    pub eos: &'a Eos,
}

impl CreateIn<'_> {
    /// Total gravitational potential per unit mass of particle j: self-gravity plus sinks.
    #[inline]
    fn phi(&self, j: usize) -> f64 {
        self.phi.get(j).copied().unwrap_or(0.0) + self.phi_sinks.get(j).copied().unwrap_or(0.0)
    }

    /// Thermal energy per unit mass of particle j, as Phantom's creation test takes it: u
    /// when evolved; (P/ρ)/(γ − 1) with the barotropic γ of ρ_j (infinite where γ = 1, which
    /// fails the test, as in Phantom); 1.5 P/ρ isothermal.
    #[inline]
    pub fn utherm(&self, j: usize) -> f64 {
        if let Some(u) = self.u {
            return u[j];
        }
        let ponrho = self.pressure[j] / self.rho[j];
        match self.eos {
            Eos::Barotropic(b) => {
                let g = b.ponrho_gamma(self.rho[j]).1;
                if g > 1.0 {
                    ponrho / (g - 1.0)
                } else {
                    f64::INFINITY
                }
            }
            _ => 1.5 * ponrho,
        }
    }
}

/// The check a candidate failed, for the debug log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fail {
    Divergence,
    SmoothingLength,
    NotPotentialMinimum,
    Thermal,
    ThermalPlusRotation,
    Unbound,
}

impl Fail {
    pub fn describe(self) -> &'static str {
        match self {
            Fail::SmoothingLength => "h > h_acc/2",
            Fail::Divergence => "div v > 0",
            Fail::NotPotentialMinimum => "not at the potential minimum of its kernel neighbours",
            Fail::Thermal => "alpha = E_therm/|E_grav| > 1/2",
            Fail::ThermalPlusRotation => "alpha + beta > 1",
            Fail::Unbound => "clump total energy > 0",
        }
    }
}

/// Energies of a clump, as Phantom's creation test computes them.
#[derive(Clone, Copy, Debug, Default)]
pub struct ClumpEnergies {
    pub ekin: f64,
    pub erot: f64,
    pub etherm: f64,
    pub egrav: f64,
}

/// The energies of the particles `idx` (candidate `i` among them) as in Phantom's
/// ptmass_create: kinetic ½ Σ m |v_i − v_j|²; rotational |(E_x, E_y, E_z)| with
/// E_x = ½ Σ m ((r_ij × v_ij)_x)² / (y_ij² + z_ij²) and likewise; thermal Σ m u_j
/// ([`CreateIn::utherm`]); gravitational G Σ_pairs m_j m_k ½ [φ(r_jk, h_j) + φ(r_jk, h_k)]
/// over the softened kernel, each pair once, plus each particle's self-energy G m² φ(0, h).
pub fn clump_energies(
    p: &Particles,
    i: usize,
    idx: &[u32],
    d: &CreateIn<'_>,
    g: f64,
) -> ClumpEnergies {
    let mut e = ClumpEnergies::default();
    let mut erot = [0.0; 3];
    for (a, &j) in idx.iter().enumerate() {
        let j = j as usize;
        let mj = p.mass(j);
        let dx = p.pos[i] - p.pos[j];
        let dv = p.vel[i] - p.vel[j];
        e.ekin += 0.5 * mj * dv.norm_squared();
        let c = dx.cross(&dv);
        for (k, r2p) in [
            dx[1] * dx[1] + dx[2] * dx[2],
            dx[0] * dx[0] + dx[2] * dx[2],
            dx[0] * dx[0] + dx[1] * dx[1],
        ]
        .into_iter()
        .enumerate()
        {
            if r2p > 0.0 {
                erot[k] += 0.5 * mj * c[k] * c[k] / r2p;
            }
        }
        e.etherm += mj * d.utherm(j);
        e.egrav += g * mj * mj * softening::potential(0.0, p.h[j]);
        for &k in &idx[a + 1..] {
            let k = k as usize;
            let r = (p.pos[k] - p.pos[j]).norm();
            let phi = 0.5 * (softening::potential(r, p.h[j]) + softening::potential(r, p.h[k]));
            e.egrav += g * mj * p.mass(k) * phi;
        }
    }
    e.erot = (erot[0] * erot[0] + erot[1] * erot[1] + erot[2] * erot[2]).sqrt();
    e
}

/// Phantom's candidate (force.F90's ipart_rhomax): the densest live gas particle above
/// ρ_crit not within r_crit of a sink with mass; the lower index on a tie.
pub fn candidate(
    p: &Particles,
    d: &CreateIn<'_>,
    sinks: &[Sink],
    sp: &SinkParams,
) -> Option<usize> {
    candidate_among(p, d, sinks, sp, 0..p.len())
}

/// [`candidate`] among the particles `among` (a distributed rank's own).
pub fn candidate_among(
    p: &Particles,
    d: &CreateIn<'_>,
    sinks: &[Sink],
    sp: &SinkParams,
    among: std::ops::Range<usize>,
) -> Option<usize> {
    let rc2 = sp.r_crit * sp.r_crit;
    // the densest, the lowest index on a tie: the same pick whatever the grouping, so by
    // chunks of plain loops (a rayon filter over every particle, once a substep with
    // individual timesteps, cost 25 instructions a particle)
    use crate::parallel::CHUNK;
    let better = |a: usize, b: usize| match d.rho[b].total_cmp(&d.rho[a]) {
        std::cmp::Ordering::Greater => b,
        std::cmp::Ordering::Less => a,
        std::cmp::Ordering::Equal => a.min(b),
    };
    let (a, n) = (among.start, among.end);
    (0..(n - a).div_ceil(CHUNK))
        .into_par_iter()
        .filter_map(|c| {
            let mut best: Option<usize> = None;
            for i in a + c * CHUNK..(a + (c + 1) * CHUNK).min(n) {
                if d.rho[i] > sp.rho_crit
                    && p.is_live_gas(i)
                    && !sinks
                        .iter()
                        .any(|s| s.mass > 0.0 && (s.pos - p.pos[i]).norm_squared() < rc2)
                {
                    best = Some(best.map_or(i, |b| better(b, i)));
                }
            }
            best
        })
        .reduce_with(better)
}

/// Test candidate `i` (Phantom's checks, in its order); on success return the clump: the
/// live gas within R h_i, `i` included, in the tree's order.
#[allow(clippy::too_many_arguments)]
pub fn test_candidate(
    p: &Particles,
    i: usize,
    d: &CreateIn<'_>,
    tree: &Tree,
    dom: &crate::boundary::Domain,
    g: f64,
    sp: &SinkParams,
    radkern: f64,
) -> Result<Vec<u32>, Fail> {
    if d.divv[i] > 0.0 {
        return Err(Fail::Divergence);
    }
    if p.h[i] > 0.5 * sp.h_acc {
        return Err(Fail::SmoothingLength);
    }
    let hcheck = radkern * p.h[i];
    let c = [p.pos[i][0], p.pos[i][1], p.pos[i][2]];
    let (mut stack, mut cand) = (Vec::new(), Vec::new());
    candidates(tree, dom, &c, &[0.0; 3], hcheck, 0.0, &mut stack, &mut cand);
    let mut clump = Vec::new();
    let mut phi_min = d.phi(i);
    for &j in &cand {
        let ju = j as usize;
        // accreted particles and fixed boundaries take no part (Phantom: not accretable)
        if !p.is_live_gas(ju) || (p.pos[ju] - p.pos[i]).norm_squared() >= hcheck * hcheck {
            continue;
        }
        phi_min = phi_min.min(d.phi(ju));
        clump.push(j);
    }
    let e = clump_energies(p, i, &clump, d, g);
    let eg = e.egrav.abs();
    let alpha = e.etherm / eg;
    let beta = e.erot / eg;
    // Phantom sets ifail at each check in turn, so the last one failed is reported
    let mut fail = None;
    if alpha > 0.5 {
        fail = Some(Fail::Thermal);
    }
    if alpha + beta > 1.0 {
        fail = Some(Fail::ThermalPlusRotation);
    }
    if d.phi(i) > phi_min {
        fail = Some(Fail::NotPotentialMinimum);
    }
    if e.ekin + e.etherm + e.egrav > 0.0 {
        fail = Some(Fail::Unbound);
    }
    match fail {
        Some(f) => Err(f),
        None => Ok(clump),
    }
}

/// Test Phantom's one candidate and, if it passes, turn its clump into a sink. Returns the new
/// sink's index.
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
    radkern: f64,
) -> Option<usize> {
    let i = candidate(p, d, sinks, sp)?;
    let clump = tested(p, i, d, (tree, dom), g, sp, time, radkern)?;
    let s = clump_sink(p, &clump, sp, time);
    if sp.debug {
        said_created(sinks.len() + 1, time, p.iorig[i], clump.len(), s.mass);
    }
    for &j in &clump {
        let j = j as usize;
        p.h[j] = -p.h[j].abs();
    }
    sinks.push(s);
    Some(sinks.len() - 1)
}

/// [`test_candidate`], its failure said in the debug log.
#[allow(clippy::too_many_arguments)]
pub fn tested(
    p: &Particles,
    i: usize,
    d: &CreateIn<'_>,
    (tree, dom): (&Tree, &crate::boundary::Domain),
    g: f64,
    sp: &SinkParams,
    time: f64,
    radkern: f64,
) -> Option<Vec<u32>> {
    match test_candidate(p, i, d, tree, dom, g, sp, radkern) {
        Ok(clump) => Some(clump),
        Err(f) => {
            if sp.debug {
                eprintln!(
                    "sink candidate particle {} at t = {time:.6e} (rho = {:.3e}): fails '{}'",
                    p.iorig[i],
                    d.rho[i],
                    f.describe()
                );
            }
            None
        }
    }
}

/// The debug log's line for sink number `number`, made from particle `iorig` and its clump.
pub fn said_created(number: usize, time: f64, iorig: i64, clump: usize, mass: f64) {
    eprintln!(
        "sink {number} created at t = {time:.6e} from particle {iorig} and {} neighbours: mass {mass:.4e}",
        clump - 1
    );
}

/// The sink a clump makes: its mass, centre of mass and momentum, and its internal angular
/// momentum as spin (the clump's particles are then to be marked accreted).
pub fn clump_sink(p: &Particles, clump: &[u32], sp: &SinkParams, time: f64) -> Sink {
    let (mut mass, mut pos, mut vel, mut l) = (0.0, V3::zeros(), V3::zeros(), V3::zeros());
    for &j in clump {
        let j = j as usize;
        let m = p.mass(j);
        mass += m;
        pos += p.pos[j] * m;
        vel += p.vel[j] * m;
        l += p.pos[j].cross(&p.vel[j]) * m;
    }
    pos /= mass;
    vel /= mass;
    let spin = l - pos.cross(&vel) * mass;
    born(sp, time, mass, [pos, vel, spin])
}

/// A sink born at `time` with `mass` and its [position, velocity, spin], all of it accreted.
pub fn born(sp: &SinkParams, time: f64, mass: f64, [pos, vel, spin]: [V3; 3]) -> Sink {
    Sink {
        mass,
        pos,
        vel,
        spin,
        maccreted: mass,
        h_acc: sp.h_acc,
        h_soft: sp.h_soft_sinkgas,
        tbirth: time,
        tlast: time,
        ..Default::default()
    }
}
