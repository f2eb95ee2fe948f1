//! Global quantities for the `.ev` file, with Phantom's column labels (phantom-formats.md §4).
//! Sums run in a fixed order so the file is the same whatever the thread count.

use crate::eos::Eos;
use crate::particles::{IBOUNDARY, IGAS};
use crate::state::State;

/// Column labels for this state (boundary particles and barotropic EOS add columns as in
/// Phantom); `c` its [`Census`].
pub fn labels(st: &State, c: &Census, calc_erot: bool) -> Vec<&'static str> {
    let mut l = vec![
        "time",
        "ekin",
        "etherm",
        "emag",
        "epot",
        "etot",
        "erad",
        "totmom",
        "angtot",
        "rho max",
        "rho ave",
        "dt",
        "totentrop",
        "rmsmach",
        "vrms",
        "xcom",
        "ycom",
        "zcom",
    ];
    if c.sums[S_BDY] > 0.0 {
        l.extend(["rho gas max", "rho gas ave", "rho bdy max", "rho bdy ave"]);
    }
    l.push("alpha max");
    if matches!(st.eos, Eos::Barotropic(_)) {
        l.extend(["temp max", "temp ave", "temp min"]);
    }
    if calc_erot {
        l.extend(["erot_x", "erot_y", "erot_z", "erot"]);
    }
    l
}

/// Particle i's part of Phantom's rotational energy columns: per axis m (r × v)_k² / r_⊥k²,
/// with r about the centre of mass `com` (v not relative to it, as Phantom).
pub fn erot_columns(st: &State, com: &[f64; 3], i: usize) -> [f64; 3] {
    let p = &st.parts;
    if p.h[i] > 0.0 {
        erot_one(&p.pos[i], &p.vel[i], p.mass(i), com)
    } else {
        [0.0; 3]
    }
}

fn erot_one(
    x: &crate::particles::V3,
    v: &crate::particles::V3,
    m: f64,
    com: &[f64; 3],
) -> [f64; 3] {
    let d = [x[0] - com[0], x[1] - com[1], x[2] - com[2]];
    let l = [
        d[1] * v[2] - d[2] * v[1],
        d[2] * v[0] - d[0] * v[2],
        d[0] * v[1] - d[1] * v[0],
    ];
    let r2 = [
        d[1] * d[1] + d[2] * d[2],
        d[0] * d[0] + d[2] * d[2],
        d[0] * d[0] + d[1] * d[1],
    ];
    let mut e = [0.0; 3];
    for k in 0..3 {
        if r2[k] > 0.0 {
            e[k] = m * l[k] * l[k] / r2[k];
        }
    }
    e
}

/// The rotational energy columns (½ the sums, and their quadrature sum) from the gas's sums
/// of [`erot_columns`], the sinks added.
fn erot_of(st: &State, gas: [f64; 3], com: &[f64; 3]) -> [f64; 4] {
    let mut e = gas;
    for s in &st.sinks {
        let es = erot_one(&s.pos, &s.vel, s.mass, com);
        for k in 0..3 {
            e[k] += es[k];
        }
    }
    let e = [0.5 * e[0], 0.5 * e[1], 0.5 * e[2]];
    [
        e[0],
        e[1],
        e[2],
        (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt(),
    ]
}

/// Totals used for conservation checks and the `.ev` file.
#[derive(Clone, Copy, Debug, Default)]
pub struct Totals {
    pub mass: f64,
    pub ekin: f64,
    pub etherm: f64,
    pub epot: f64,
    pub etot: f64,
    pub mom: [f64; 3],
    pub angmom: [f64; 3],
}

impl Totals {
    pub fn totmom(&self) -> f64 {
        (self.mom[0].powi(2) + self.mom[1].powi(2) + self.mom[2].powi(2)).sqrt()
    }
    pub fn angtot(&self) -> f64 {
        (self.angmom[0].powi(2) + self.angmom[1].powi(2) + self.angmom[2].powi(2)).sqrt()
    }
}

pub fn totals(st: &State) -> Totals {
    totals_over(st, &Whole(st.parts.len()))
}

/// [`totals`] over `over`'s particles (every rank's, where they are distributed).
pub fn totals_over(st: &State, over: &impl Over) -> Totals {
    totals_of(st, &over.chunk_sums(|i| columns(st, i)))
}

/// Particle i's terms of [`totals`]: mass, kinetic, thermal and potential energy, momentum,
/// angular momentum — what Phantom's energies count: every particle not accreted, fixed walls
/// included (the cloud analysis, analysis::energies, takes the live gas alone).
pub fn columns(st: &State, i: usize) -> [f64; 10] {
    let p = &st.parts;
    if !p.is_alive(i) {
        return [0.0; 10];
    }
    let m = p.mass(i);
    let (v, x) = (p.vel[i], p.pos[i]);
    // Phantom writes the constant 1.5 polyk for isothermal-type builds (not Σ m u)
    let etherm = match st.eos {
        Eos::Adiabatic { .. } => m * p.u[i],
        _ => 0.0,
    };
    let poten = st.derived.poten.get(i).copied().unwrap_or(0.0);
    let l = x.cross(&v) * m;
    [
        m,
        0.5 * m * v.norm_squared(),
        etherm,
        poten,
        m * v[0],
        m * v[1],
        m * v[2],
        l[0],
        l[1],
        l[2],
    ]
}

/// [`totals`] from the partial sums of its [`columns`] (in the order of
/// [`crate::parallel::chunk_sums`]; each column totalled as [`crate::parallel::det_sum`] and
/// [`crate::parallel::det_sum3`] would).
pub fn totals_of(st: &State, parts: &[[f64; 10]]) -> Totals {
    use crate::parallel::{total, total3};
    let col = |k: usize| total(&parts.iter().map(|p| [p[k]]).collect::<Vec<_>>());
    let vec3 = |k: usize| {
        total3(
            &parts
                .iter()
                .map(|p| [p[k], p[k + 1], p[k + 2]])
                .collect::<Vec<_>>(),
        )
    };
    let mass = col(0);
    let ekin = col(1);
    let etherm = match st.eos {
        Eos::Adiabatic { .. } => col(2),
        _ => 1.5 * st.eos.polyk(),
    };
    let epot = col(3);
    let mut mom = vec3(4);
    let mut angmom = vec3(7);
    for s in &st.sinks {
        for (k, m) in mom.iter_mut().enumerate() {
            *m += s.mass * s.vel[k];
        }
        let l = s.pos.cross(&s.vel) * s.mass + s.spin;
        for k in 0..3 {
            angmom[k] += l[k];
        }
    }
    let mass = mass + st.sinks.iter().map(|s| s.mass.max(0.0)).sum::<f64>();
    let epot = epot + st.derived.epot_ss;
    let ekin = ekin
        + st.sinks
            .iter()
            .map(|s| 0.5 * s.mass * s.vel.norm_squared())
            .sum::<f64>();
    Totals {
        mass,
        ekin,
        etherm,
        epot,
        etot: ekin + etherm + epot,
        mom,
        angmom,
    }
}

/// Where sums and extremes over the particles are made: one rank's whole state
/// ([`Whole`]), or every rank's own particles (the distributed run's).
pub trait Over {
    /// The particles this rank visits for the extremes.
    fn range(&self) -> std::ops::Range<usize>;
    /// Partial sums of `f` over every particle, as [`crate::parallel::chunk_sums`] makes them
    /// on one rank.
    fn chunk_sums<const K: usize>(&self, f: impl Fn(usize) -> [f64; K] + Sync) -> Vec<[f64; K]>;
    /// Each entry, the largest over the ranks.
    fn max(&self, v: &mut [f64]);
}

/// A state held whole: its `n` particles.
pub struct Whole(pub usize);

impl Over for Whole {
    fn range(&self) -> std::ops::Range<usize> {
        0..self.0
    }
    fn chunk_sums<const K: usize>(&self, f: impl Fn(usize) -> [f64; K] + Sync) -> Vec<[f64; K]> {
        crate::parallel::chunk_sums(self.0, f)
    }
    fn max(&self, _: &mut [f64]) {}
}

// The sums of a census ([`census_columns`]).
const S_LIVE: usize = 0;
const S_RHO: usize = 1;
const S_ENTROPY: usize = 2;
const S_V2: usize = 3;
const S_MACH2: usize = 4;
const S_MASS: usize = 5;
const S_MX: usize = 6;
const S_GAS: usize = 9;
const S_RHO_GAS: usize = 10;
const S_BDY: usize = 11;
const S_RHO_BDY: usize = 12;
const S_TEMP: usize = 13;
const S_WALLS: usize = 14;
const S_MV: usize = 15;
const NSUM: usize = 16;
// Its extremes: the largest ρ of the live, gas and boundary particles, α, T, and −T.
const NMAX: usize = 6;

/// What a `.ev` row and the conservation watch read of the particles beside the
/// [`Totals`]: sums over them (made in the same fixed order as the totals, so a row is the
/// same on any number of threads or ranks) and their extremes.
#[derive(Clone, Debug)]
pub struct Census {
    sums: [f64; NSUM],
    max: [f64; NMAX],
    /// The rotational energy columns, when asked for.
    erot: Option<[f64; 4]>,
}

impl Census {
    /// Live particles not gas (walls): the watch then does not follow momentum.
    pub fn walls(&self) -> bool {
        self.sums[S_WALLS] > 0.0
    }
    /// Σ m|v| of the live particles (the sinks not counted).
    pub fn sum_mv(&self) -> f64 {
        self.sums[S_MV]
    }
}

/// ρ of particle i: the density pass's, or from h before there was one.
fn rho_of(st: &State, i: usize) -> f64 {
    if st.derived.rho.len() == st.parts.len() {
        st.derived.rho[i]
    } else {
        st.rho_from_h(i)
    }
}

/// T = μ m_u (P/ρ) / k_B in kelvin (barotropic), `tfac` the factor of P/ρ.
fn temperature(st: &State, i: usize, tfac: f64) -> f64 {
    let r = rho_of(st, i);
    tfac * st.eos.pressure_cs(r, 0.0).0 / r
}

/// Particle i's terms of a census' sums.
pub fn census_columns(st: &State, i: usize, tfac: f64) -> [f64; NSUM] {
    let p = &st.parts;
    let mut c = [0.0; NSUM];
    let r = rho_of(st, i);
    if p.itype[i] == IBOUNDARY {
        c[S_BDY] = 1.0;
        c[S_RHO_BDY] = r;
    }
    if p.h[i] <= 0.0 {
        return c;
    }
    if p.itype[i] == IGAS {
        c[S_GAS] = 1.0;
        c[S_RHO_GAS] = r;
    }
    let n = p.len();
    let u = p.u.get(i).copied().unwrap_or(0.0);
    let (pr, cs0) = st.eos.pressure_cs(r, u);
    let cs = if st.derived.cs.len() == n {
        st.derived.cs[i]
    } else {
        cs0
    };
    let m = p.mass(i);
    let v2 = p.vel[i].norm_squared();
    c[S_LIVE] = 1.0;
    c[S_RHO] = r;
    c[S_ENTROPY] = m * pr / r.powf(st.eos.gamma());
    c[S_V2] = v2;
    c[S_MACH2] = if cs > 0.0 { v2 / (cs * cs) } else { 0.0 };
    c[S_MASS] = m;
    for k in 0..3 {
        c[S_MX + k] = m * p.pos[i][k];
    }
    if let Eos::Barotropic(_) = st.eos {
        c[S_TEMP] = temperature(st, i, tfac);
    }
    c[S_WALLS] = f64::from(u8::from(!p.is_live_gas(i)));
    c[S_MV] = m * p.vel[i].norm();
    c
}

/// The census of `st` over `over`'s particles (collective where they are distributed).
pub fn census(st: &State, mu: f64, calc_erot: bool, over: &impl Over) -> Census {
    let tfac = crate::units::temperature_of_cs2(1.0, mu, &st.units);
    let parts = over.chunk_sums(|i| census_columns(st, i, tfac));
    let mut sums = [0.0; NSUM];
    for p in &parts {
        for k in 0..NSUM {
            sums[k] += p[k];
        }
    }
    let baro = matches!(st.eos, Eos::Barotropic(_));
    let p = &st.parts;
    let mut max = [0.0, 0.0, 0.0, 0.0, 0.0, f64::NEG_INFINITY];
    for i in over.range() {
        let r = rho_of(st, i);
        if p.itype[i] == IBOUNDARY {
            max[2] = max[2].max(r);
        }
        if p.h[i] <= 0.0 {
            continue;
        }
        max[0] = max[0].max(r);
        if p.itype[i] == IGAS {
            max[1] = max[1].max(r);
        }
        max[3] = max[3].max(p.alpha[i]);
        if baro {
            let t = temperature(st, i, tfac);
            max[4] = max[4].max(t);
            max[5] = max[5].max(-t);
        }
    }
    over.max(&mut max);
    let mut c = Census {
        sums,
        max,
        erot: None,
    };
    if calc_erot {
        let com = centre_of_mass(st, &c);
        let parts = over.chunk_sums(|i| erot_columns(st, &com, i));
        c.erot = Some(erot_of(st, crate::parallel::total3(&parts), &com));
    }
    c
}

/// The centre of mass of the live particles and the sinks.
fn centre_of_mass(st: &State, c: &Census) -> [f64; 3] {
    let mut com = [c.sums[S_MX], c.sums[S_MX + 1], c.sums[S_MX + 2]];
    let mut mt = c.sums[S_MASS];
    for s in &st.sinks {
        mt += s.mass;
        for (k, x) in com.iter_mut().enumerate() {
            *x += s.mass * s.pos[k];
        }
    }
    if mt > 0.0 {
        com.iter_mut().for_each(|x| *x /= mt);
    }
    com
}

/// One `.ev` row matching [`labels`]; `t` = [`totals`] and `c` = [`census`] of the same state
/// (computed once by the caller, who also hands them to the conservation watch).
pub fn row(st: &State, t: &Totals, c: &Census, dt: f64) -> Vec<f64> {
    let s = &c.sums;
    let mean = |sum: usize, count: usize| {
        if s[count] > 0.0 {
            s[sum] / s[count]
        } else {
            0.0
        }
    };
    let nl = s[S_LIVE].max(1.0);
    let com = centre_of_mass(st, c);
    let mut r = vec![
        st.time,
        t.ekin,
        t.etherm,
        0.0,
        t.epot,
        t.etot,
        0.0,
        t.totmom(),
        t.angtot(),
        c.max[0],
        mean(S_RHO, S_LIVE),
        dt,
        s[S_ENTROPY],
        (s[S_MACH2] / nl).sqrt(),
        (s[S_V2] / nl).sqrt(),
        com[0],
        com[1],
        com[2],
    ];
    if s[S_BDY] > 0.0 {
        r.extend([
            c.max[1],
            mean(S_RHO_GAS, S_GAS),
            c.max[2],
            mean(S_RHO_BDY, S_BDY),
        ]);
    }
    r.push(c.max[3]);
    if let Eos::Barotropic(_) = st.eos {
        let tmin = -c.max[5];
        r.extend([
            c.max[4],
            s[S_TEMP] / nl,
            if tmin.is_finite() { tmin } else { 0.0 },
        ]);
    }
    if let Some(e) = c.erot {
        r.extend(e);
    }
    r
}
