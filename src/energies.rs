//! Global quantities for the `.ev` file, with Phantom's column labels (phantom-formats.md §4).
//! Sums run in a fixed order so the file is the same whatever the thread count.

use crate::eos::Eos;
use crate::parallel::det_sum3;
use crate::particles::{IBOUNDARY, IGAS};
use crate::state::State;

/// Column labels for this state (boundary particles and barotropic EOS add columns as in Phantom).
pub fn labels(st: &State, calc_erot: bool) -> Vec<&'static str> {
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
    if st.parts.count_of_type(IBOUNDARY) > 0 {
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

/// Phantom's rotational energy columns: per axis ½ Σ m (r × v)_k² / r_⊥k², with r about the
/// centre of mass (v not relative to it, as Phantom), and their quadrature sum.
fn erot(st: &State, com: &[f64; 3]) -> [f64; 4] {
    let p = &st.parts;
    let one = |x: &crate::particles::V3, v: &crate::particles::V3, m: f64| {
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
    };
    let mut e = det_sum3(p.len(), |i| {
        if p.h[i] > 0.0 {
            one(&p.pos[i], &p.vel[i], p.mass(i))
        } else {
            [0.0; 3]
        }
    });
    for s in &st.sinks {
        let es = one(&s.pos, &s.vel, s.mass);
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
    totals_of(
        st,
        &crate::parallel::chunk_sums(st.parts.len(), |i| columns(st, i)),
    )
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

/// One `.ev` row matching [`labels`]; `t` = [`totals`] of the same state (computed once by the caller, who also
/// hands it to the conservation watch).
pub fn row(st: &State, t: &Totals, dt: f64, mu: f64, calc_erot: bool) -> Vec<f64> {
    let p = &st.parts;
    let n = p.len();
    let rho = |i: usize| {
        if st.derived.rho.len() == n {
            st.derived.rho[i]
        } else {
            st.rho_from_h(i)
        }
    };
    let gas: Vec<usize> = (0..n)
        .filter(|&i| p.itype[i] == IGAS && p.h[i] > 0.0)
        .collect();
    let bdy: Vec<usize> = (0..n).filter(|&i| p.itype[i] == IBOUNDARY).collect();
    let live: Vec<usize> = (0..n).filter(|&i| p.h[i] > 0.0).collect();
    let maxave = |idx: &[usize]| {
        if idx.is_empty() {
            return (0.0, 0.0);
        }
        let mx = idx.iter().map(|&i| rho(i)).fold(0.0, f64::max);
        let av = idx.iter().map(|&i| rho(i)).sum::<f64>() / idx.len() as f64;
        (mx, av)
    };
    let (rmax, rave) = maxave(&live);
    let gamma = st.eos.gamma();
    let cs = |i: usize| {
        if st.derived.cs.len() == n {
            st.derived.cs[i]
        } else {
            st.eos
                .pressure_cs(rho(i), p.u.get(i).copied().unwrap_or(0.0))
                .1
        }
    };
    let totentrop: f64 = live
        .iter()
        .map(|&i| {
            let r = rho(i);
            let pr = st.eos.pressure_cs(r, p.u.get(i).copied().unwrap_or(0.0)).0;
            p.mass(i) * pr / r.powf(gamma)
        })
        .sum();
    let nl = live.len().max(1) as f64;
    let v2 = live.iter().map(|&i| p.vel[i].norm_squared()).sum::<f64>() / nl;
    let mach2 = live
        .iter()
        .map(|&i| {
            let c = cs(i);
            if c > 0.0 {
                p.vel[i].norm_squared() / (c * c)
            } else {
                0.0
            }
        })
        .sum::<f64>()
        / nl;
    let mut com = [0.0; 3];
    let mut mt = 0.0;
    for &i in &live {
        let m = p.mass(i);
        mt += m;
        for (k, c) in com.iter_mut().enumerate() {
            *c += m * p.pos[i][k];
        }
    }
    for s in &st.sinks {
        mt += s.mass;
        for (k, c) in com.iter_mut().enumerate() {
            *c += s.mass * s.pos[k];
        }
    }
    if mt > 0.0 {
        com.iter_mut().for_each(|c| *c /= mt);
    }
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
        rmax,
        rave,
        dt,
        totentrop,
        mach2.sqrt(),
        v2.sqrt(),
        com[0],
        com[1],
        com[2],
    ];
    if !bdy.is_empty() {
        let (gm, ga) = maxave(&gas);
        let (bm, ba) = maxave(&bdy);
        r.extend([gm, ga, bm, ba]);
    }
    r.push(live.iter().map(|&i| p.alpha[i]).fold(0.0, f64::max));
    if let Eos::Barotropic(_) = st.eos {
        // T = μ m_u (P/ρ) / k_B in kelvin
        let tfac = crate::units::temperature_of_cs2(1.0, mu, &st.units);
        let temps: Vec<f64> = live
            .iter()
            .map(|&i| tfac * st.eos.pressure_cs(rho(i), 0.0).0 / rho(i))
            .collect();
        let tmax = temps.iter().cloned().fold(0.0, f64::max);
        let tmin = temps.iter().cloned().fold(f64::INFINITY, f64::min);
        let tave = temps.iter().sum::<f64>() / temps.len().max(1) as f64;
        r.extend([tmax, tave, if tmin.is_finite() { tmin } else { 0.0 }]);
    }
    if calc_erot {
        r.extend(erot(st, &com));
    }
    r
}
