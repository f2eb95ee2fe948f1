//! Mapping between the engine's [`State`] and Phantom's dump layout (phantom-formats.md §1.5–1.9):
//! which header tags and arrays a Phantom build with the same physics writes, in its order.

use super::dump::{Block, DType, Data, Dump};
use crate::boundary::Domain;
use crate::eos::{Barotropic, Eos};
use crate::error::{Error, Result};
use crate::particles::{IGAS, Particles, Sink, V3};
use crate::state::State;
use crate::units::Units;
use std::ops::Range;
use std::path::Path;

/// Dump-format version we write (the Phantom release whose layout we follow).
pub const FORMAT_VERSION: (i64, i64, i64) = (2026, 0, 1);

/// Run parameters that go into the header alongside the state.
#[derive(Clone, Debug)]
pub struct HeaderParams {
    pub dtmax: f64,
    pub tolh: f64,
    pub c_cour: f64,
    pub c_force: f64,
    pub alpha: f64,
    pub alphau: f64,
    pub curlv: bool,
    /// The viscosity switch is on: full dumps carry the accelerations its next ∇·a is taken
    /// of ([`ACC_TAGS`]).
    pub switch: bool,
}

/// The accelerations of the last force pass (SPH, self-gravity and the sinks' pull), in a full
/// dump of a run with the viscosity switch: the ∇·a the switch takes at the first step after a
/// restart (as a run going on would take it) without Phantom's extra force pass of a fresh start
/// (get_derivs_initial). sph's own arrays; Phantom, Splash and sarracen read them as any other.
pub const ACC_TAGS: [&str; 3] = ["fx", "fy", "fz"];

/// The file identifier: `FT:Phantom:sph-<version>:<sha> (hydro[+grav]): <date>`.
pub fn fileid(full: bool, gravity: bool, when: &str) -> String {
    format!(
        "{}T:Phantom:sph-{}:{} (hydro{}): {}",
        if full { 'F' } else { 'S' },
        env!("CARGO_PKG_VERSION"),
        option_env!("SPH_GIT_SHA").unwrap_or("0000000"),
        if gravity { "+grav" } else { "" },
        when
    )
}

/// Build the dump of a state. `full = false` gives a small dump (positions and h only).
pub fn to_dump(st: &State, hp: &HeaderParams, full: bool, fileid: &str) -> Dump {
    let all = 0..st.parts.len();
    to_dump_of(st, hp, full, fileid, types_of(st, all.clone()), all)
}

/// How many of the particles `r` of the state are of each type.
pub fn types_of(st: &State, r: Range<usize>) -> [i64; 8] {
    let mut npartoftype = [0i64; 8];
    for &t in &st.parts.itype[r] {
        npartoftype[(t.clamp(1, 8) - 1) as usize] += 1;
    }
    npartoftype
}

/// [`to_dump`] of the particles `sel` of a state, part of a run of `npartoftype` particles of
/// each type (a rank's own, distributed): the header counts the whole run, and its arrays are
/// those the whole run's dump holds.
pub fn to_dump_of(
    st: &State,
    hp: &HeaderParams,
    full: bool,
    fileid: &str,
    npartoftype: [i64; 8],
    sel: Range<usize>,
) -> Dump {
    let p = &st.parts;
    // (an array "of every particle" has an entry for each of the state's, `r` among them)
    let all = p.len();
    let n = sel.len();
    let mut d = Dump::new(fileid, !full);
    let ntot: i64 = npartoftype.iter().sum();
    let nsink = st.sinks.len();
    // block 1: default int
    d.push_int(DType::Int, "nparttot", ntot);
    d.push_int(DType::Int, "ntypes", 8);
    for c in npartoftype {
        d.push_int(DType::Int, "npartoftype", c);
    }
    for (tag, v) in [
        ("nblocks", 1),
        ("nptmass", nsink as i64),
        ("ndustlarge", 0),
        ("ndustsmall", 0),
        ("idust", 7),
        ("idtmax_n", 1),
        ("idtmax_frac", 0),
        ("idumpfile", st.idumpfile),
        ("majorv", FORMAT_VERSION.0),
        ("minorv", FORMAT_VERSION.1),
        ("microv", FORMAT_VERSION.2),
        ("isink", 0),
    ] {
        d.push_int(DType::Int, tag, v);
    }
    d.push_int(DType::I4, "iexternalforce", 0);
    d.push_int(DType::I4, "ieos", st.eos.ieos() as i64);
    if st.domain.any_periodic() {
        let bits = st
            .domain
            .periodic
            .iter()
            .enumerate()
            .map(|(k, &b)| (b as i64) << k)
            .sum();
        d.push_int(DType::I4, "iperiodic", bits);
    }
    d.push_int(DType::I8, "nparttot", ntot);
    d.push_int(DType::I8, "ntypes", 8);
    for c in npartoftype {
        d.push_int(DType::I8, "npartoftype", c);
    }
    let polyk = st.eos.polyk();
    let r = |d: &mut Dump, tag: &str, v: f64| d.push_real(DType::Real, tag, v);
    r(&mut d, "gamma", st.eos.gamma());
    r(&mut d, "RK2", 1.5 * polyk);
    r(&mut d, "polyk2", st.polyk2);
    r(&mut d, "qfacdisc", 0.75);
    r(&mut d, "qfacdisc2", 0.75);
    r(&mut d, "cs_min", 0.0);
    r(&mut d, "time", st.time);
    r(&mut d, "dtmax", hp.dtmax);
    r(&mut d, "rhozero", st.rhozero);
    r(&mut d, "hfact", st.hfact);
    r(&mut d, "tolh", hp.tolh);
    r(&mut d, "C_cour", hp.c_cour);
    r(&mut d, "C_force", hp.c_force);
    r(&mut d, "alpha", hp.alpha);
    r(&mut d, "alphau", hp.alphau);
    r(&mut d, "alphaB", 1.0);
    for m in p.massoftype {
        r(&mut d, "massoftype", m);
    }
    r(&mut d, "Bextx", 0.0);
    r(&mut d, "Bexty", 0.0);
    r(&mut d, "Bextz", 0.0);
    r(&mut d, "dum", 0.0);
    if st.domain.any_periodic() {
        for (k, ax) in ["x", "y", "z"].iter().enumerate() {
            r(&mut d, &format!("{ax}min"), st.domain.min[k]);
            r(&mut d, &format!("{ax}max"), st.domain.max[k]);
        }
    }
    r(
        &mut d,
        "get_conserv",
        if st.fresh_start { 1.0 } else { -1.0 },
    );
    for (tag, v) in ["mtot_in", "etot_in", "angtot_in", "totmom_in"]
        .iter()
        .zip(st.conserv_in)
    {
        r(&mut d, tag, v);
    }
    let u = st.units;
    d.push_real(DType::R8, "udist", u.udist);
    d.push_real(DType::R8, "umass", u.umass);
    d.push_real(DType::R8, "utime", u.utime);
    d.push_real(DType::R8, "umagfd", u.umagfd());

    // block 1: particles
    let mut gas = Block {
        n,
        arrays: Vec::new(),
    };
    if npartoftype[1..].iter().any(|&c| c > 0) {
        gas.arrays.push((
            "itype".into(),
            Data::I1(p.itype[sel.clone()].iter().map(|&t| t as i8).collect()),
        ));
    }
    let comp = |v: &[V3], k: usize| Data::Real(v[sel.clone()].iter().map(|x| x[k]).collect());
    if full {
        gas.arrays
            .push(("iorig".into(), Data::I8(p.iorig[sel.clone()].to_vec())));
    }
    for (k, tag) in ["x", "y", "z"].iter().enumerate() {
        gas.arrays.push((tag.to_string(), comp(&p.pos, k)));
    }
    if full {
        for (k, tag) in ["vx", "vy", "vz"].iter().enumerate() {
            gas.arrays.push((tag.to_string(), comp(&p.vel, k)));
        }
        if st.eos.has_u() {
            gas.arrays
                .push(("u".into(), Data::Real(p.u[sel.clone()].to_vec())));
        }
        if matches!(st.eos, Eos::Barotropic(_)) {
            let pr = if st.derived.pressure.len() == all {
                st.derived.pressure[sel.clone()].to_vec()
            } else {
                sel.clone()
                    .map(|i| st.eos.pressure_cs(st.rho_from_h(i), 0.0).0)
                    .collect()
            };
            gas.arrays.push(("pressure".into(), Data::Real(pr)));
        }
    }
    gas.arrays.push((
        "h".into(),
        Data::R4(p.h[sel.clone()].iter().map(|&x| x as f32).collect()),
    ));
    if full {
        let f4 = |v: &[f64]| {
            Data::R4(if v.len() == all {
                v[sel.clone()].iter().map(|&x| x as f32).collect()
            } else {
                vec![0.0; n]
            })
        };
        gas.arrays.push(("alpha".into(), f4(&p.alpha)));
        gas.arrays.push(("divv".into(), f4(&st.derived.divv)));
        if hp.curlv {
            for (k, tag) in ["curlvx", "curlvy", "curlvz"].iter().enumerate() {
                let c: Vec<f32> = if st.derived.curlv.len() == all {
                    st.derived.curlv[sel.clone()]
                        .iter()
                        .map(|v| v[k] as f32)
                        .collect()
                } else {
                    vec![0.0; n]
                };
                gas.arrays.push((tag.to_string(), Data::R4(c)));
            }
        }
        if st.gravity {
            gas.arrays.push(("poten".into(), f4(&st.derived.poten)));
        }
        if st.derived.dtstep.len() == all {
            gas.arrays.push(("dt".into(), f4(&st.derived.dtstep)));
        }
        let (acc, ext) = (&st.derived.acc, &st.derived.ext_acc);
        if hp.switch && acc.len() == all {
            for (k, tag) in ACC_TAGS.iter().enumerate() {
                let a = sel
                    .clone()
                    .map(|i| (acc[i][k] + ext.get(i).map_or(0.0, |e| e[k])) as f32);
                gas.arrays.push((tag.to_string(), Data::R4(a.collect())));
            }
        }
    }
    d.blocks.push(gas);

    // block 2: sinks, all default real (Splash maps them by position)
    let mut sb = Block {
        n: nsink,
        arrays: Vec::new(),
    };
    if nsink > 0 {
        let col = |f: &dyn Fn(&Sink) -> f64| Data::Real(st.sinks.iter().map(f).collect());
        let extra = |s: &Sink, tag: &str| {
            s.extra
                .iter()
                .find(|(t, _)| t == tag)
                .map_or(0.0, |(_, v)| *v)
        };
        for tag in SINK_TAGS {
            let data = match *tag {
                "x" => col(&|s| s.pos[0]),
                "y" => col(&|s| s.pos[1]),
                "z" => col(&|s| s.pos[2]),
                "m" => col(&|s| s.mass),
                "h" => col(&|s| s.h_acc),
                "hsoft" => col(&|s| s.h_soft),
                "maccreted" => col(&|s| s.maccreted),
                "spinx" => col(&|s| s.spin[0]),
                "spiny" => col(&|s| s.spin[1]),
                "spinz" => col(&|s| s.spin[2]),
                "tlast" => col(&|s| s.tlast),
                "mdotav" => col(&|s| s.mdotav),
                "mprev" => col(&|s| s.mprev),
                "tbirth" => col(&|s| s.tbirth),
                t => col(&|s| extra(s, t)),
            };
            sb.arrays.push((tag.to_string(), data));
        }
        if full {
            for (k, tag) in ["vx", "vy", "vz"].iter().enumerate() {
                sb.arrays.push((tag.to_string(), col(&|s| s.vel[k])));
            }
        }
    }
    d.blocks.push(sb);
    d
}

/// The 30 sink properties of Phantom HEAD, in order (velocities follow in full dumps).
pub const SINK_TAGS: &[&str] = &[
    "x",
    "y",
    "z",
    "m",
    "h",
    "hsoft",
    "maccreted",
    "spinx",
    "spiny",
    "spinz",
    "tlast",
    "lum",
    "Teff",
    "Reff",
    "mdotloss",
    "mdotav",
    "mprev",
    "massenc",
    "J2",
    "Rstrom",
    "rate_ion",
    "tbirth",
    "vwind",
    "Twind",
    "ieject",
    "sftype",
    "nseed",
    "Rbondi",
    "Pr_Bondi",
    "alpha",
];

/// Read a dump file into a state (EOS from the header; the run may replace it from its `.in`).
pub fn read_state(path: &Path) -> Result<State> {
    from_dump(&read_dump(path)?, path)
}

/// Read a dump file; one that would not fit in the memory available is refused first
/// ([`super::fits`]).
pub fn read_dump(path: &Path) -> Result<Dump> {
    read_dump_part(path, None)
}

/// [`read_dump`] of the particles `want` alone (in the file's order), where a rank of a
/// distributed run reads its share: the memory check counts that share.
pub fn read_dump_part(path: &Path, want: Option<std::ops::Range<usize>>) -> Result<Dump> {
    std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if let (Some((n, len)), Some(avail)) = (
        super::fits::declared_particles(path),
        super::fits::available(),
    ) {
        let (ranks, on) = (
            crate::ranks::world().size(),
            crate::ranks::world().on_node(),
        );
        // (a share: its particles, and as much of the file)
        match &want {
            Some(w) => {
                let k = (w.end.min(n as usize).saturating_sub(w.start)) as u64;
                let part = len.saturating_mul(k) / n.max(1);
                super::fits::check_share(n, k, part, avail, ranks, on)
            }
            None => super::fits::check(n, len, avail, ranks, on),
        }
        .map_err(|m| Error::dump(path, m))?;
    }
    Dump::read_file(path, want).map_err(|m| Error::dump(path, m))
}

/// The state of the particles `want` of a dump file (see [`read_dump_part`]).
pub fn read_state_part(path: &Path, want: std::ops::Range<usize>) -> Result<State> {
    from_dump(&read_dump_part(path, Some(want))?, path)
}

pub fn from_dump(d: &Dump, path: &Path) -> Result<State> {
    let err = |m: String| Error::dump(path, m);
    let gas = d
        .blocks
        .first()
        .ok_or_else(|| err("no particle block".into()))?;
    let n = gas.n;
    // (a dump read in part: its particles' place among the file's)
    let (first, n_file) = d.part.as_ref().map_or((0, n), |p| (p.range.start, p.total));
    if let Some(nt) = d.int("nparttot")
        && nt as usize != n_file
    {
        return Err(err(format!(
            "header says nparttot = {nt} but the particle block holds {n_file}"
        )));
    }
    if n_file == 0 {
        return Err(err("the dump holds no particles".into()));
    }
    // particle numbers in messages are the file's, from 1
    let no = |i: usize| first + i + 1;
    let real = |tag: &str| -> Result<Vec<f64>> {
        gas.get(tag)
            .map(|a| a.to_f64())
            .ok_or_else(|| err(format!("array '{tag}' missing")))
    };
    let (x, y, z, h) = (real("x")?, real("y")?, real("z")?, real("h")?);
    let small = !d.is_full() || gas.get("vx").is_none();
    let (vx, vy, vz) = if small {
        (vec![0.0; n], vec![0.0; n], vec![0.0; n])
    } else {
        (real("vx")?, real("vy")?, real("vz")?)
    };
    let mut p = Particles::default();
    let mass = d.array("massoftype");
    for (k, m) in mass.iter().take(8).enumerate() {
        p.massoftype[k] = *m;
    }
    let itype: Vec<u8> = match gas.get("itype") {
        Some(a) => (0..n).map(|i| a.get(i).abs() as u8).collect(),
        None => vec![IGAS; n],
    };
    for i in 0..n {
        let pos = V3::new(x[i], y[i], z[i]);
        let vel = V3::new(vx[i], vy[i], vz[i]);
        if !(pos.iter().all(|v| v.is_finite())) {
            return Err(err(format!("particle {}: position is not finite", no(i))));
        }
        if !(vel.iter().all(|v| v.is_finite())) {
            return Err(err(format!("particle {}: velocity is not finite", no(i))));
        }
        if !h[i].is_finite() || h[i] == 0.0 {
            return Err(err(format!(
                "particle {}: smoothing length h = {} (must be finite and non-zero)",
                no(i),
                h[i]
            )));
        }
        let t = itype[i];
        if !(1..=8).contains(&t) {
            return Err(err(format!(
                "particle {}: type {t} is not supported",
                no(i)
            )));
        }
        if p.massoftype[(t - 1) as usize].is_nan() || p.massoftype[(t - 1) as usize] <= 0.0 {
            return Err(err(format!(
                "particle {}: massoftype({t}) = {} (must be > 0)",
                no(i),
                p.massoftype[(t - 1) as usize]
            )));
        }
        p.push(pos, vel, h[i], t);
    }
    if let Some(Data::I8(io)) = gas.get("iorig") {
        p.iorig = io.clone();
    }
    if let Some(a) = gas.get("alpha") {
        p.alpha = a.to_f64();
    }
    let ieos = d.int("ieos").unwrap_or(1);
    let gamma = d.real("gamma").unwrap_or(5.0 / 3.0);
    let polyk = d.real("RK2").unwrap_or(0.0) / 1.5;
    if let Some(a) = gas.get("u") {
        p.u = a.to_f64();
        if let Some(i) = p.u.iter().position(|u| !u.is_finite() || *u < 0.0) {
            return Err(err(format!(
                "particle {}: u = {} (must be finite and >= 0)",
                no(i),
                p.u[i]
            )));
        }
    }
    let units = Units {
        udist: d.real("udist").unwrap_or(1.0),
        umass: d.real("umass").unwrap_or(1.0),
        utime: d.real("utime").unwrap_or(1.0),
    };
    // a dump does not carry the barotropic thresholds: Phantom's defaults (g/cm³, as in the
    // .in), in code units; `sph run` replaces them with the .in's
    let ud = units.unit_density();
    let eos = match ieos {
        2 => Eos::Adiabatic { gamma },
        8 => Eos::Barotropic(Barotropic::new(
            polyk,
            [1e-13 / ud, 1e-10 / ud, 1e-3 / ud, 1e-1 / ud],
            [1.4, 1.1, 5.0 / 3.0, 1.1],
        )),
        _ => Eos::Isothermal { cs2: polyk },
    };
    let mut domain = Domain::open();
    let bounds: Option<Vec<f64>> = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"]
        .iter()
        .map(|t| d.real(t))
        .collect();
    if let Some(b) = bounds {
        domain.min = V3::new(b[0], b[2], b[4]);
        domain.max = V3::new(b[1], b[3], b[5]);
        let bits = d.int("iperiodic").unwrap_or(7);
        domain.periodic = [bits & 1 != 0, bits & 2 != 0, bits & 4 != 0];
    }
    let hfact = d.real("hfact").unwrap_or(1.2);
    let mut st = State::new(p, domain, units, eos, hfact);
    st.time = d.real("time").unwrap_or(0.0);
    st.rhozero = d.real("rhozero").unwrap_or(0.0);
    st.polyk2 = d.real("polyk2").unwrap_or(0.0).max(0.0);
    st.gravity = d.fileid.contains("+grav");
    st.fresh_start = d.real("get_conserv").unwrap_or(1.0) > 0.0;
    for (k, tag) in ["mtot_in", "etot_in", "angtot_in", "totmom_in"]
        .iter()
        .enumerate()
    {
        st.conserv_in[k] = d.real(tag).unwrap_or(0.0);
    }
    st.idumpfile = d.int("idumpfile").unwrap_or(0);
    if let Some(pot) = gas.get("poten") {
        st.derived.poten = pot.to_f64();
    }
    if let Some(dv) = gas.get("divv") {
        st.derived.divv = dv.to_f64();
    }
    if let Some(dt) = gas.get("dt") {
        st.derived.dtstep = dt.to_f64();
    }
    if let Some(pr) = gas.get("pressure") {
        st.derived.pressure = pr.to_f64();
    }
    // the last force pass's accelerations (a run with the switch): all three or none
    if let [Some(ax), Some(ay), Some(az)] = ACC_TAGS.map(|t| gas.get(t)) {
        let (ax, ay, az) = (ax.to_f64(), ay.to_f64(), az.to_f64());
        st.derived.acc = (0..n).map(|i| V3::new(ax[i], ay[i], az[i])).collect();
        if let Some(i) = st
            .derived
            .acc
            .iter()
            .position(|a| !a.iter().all(|c| c.is_finite()))
        {
            return Err(err(format!(
                "particle {}: acceleration ({}) is not finite",
                no(i),
                ACC_TAGS.join(", ")
            )));
        }
    }
    if let Some(sb) = d.blocks.get(1) {
        for k in 0..sb.n {
            let g = |tag: &str| sb.get(tag).map_or(0.0, |a| a.get(k));
            let mut s = Sink {
                pos: V3::new(g("x"), g("y"), g("z")),
                mass: g("m"),
                h_acc: g("h"),
                h_soft: g("hsoft"),
                maccreted: g("maccreted"),
                spin: V3::new(g("spinx"), g("spiny"), g("spinz")),
                tlast: g("tlast"),
                mdotav: g("mdotav"),
                mprev: g("mprev"),
                tbirth: g("tbirth"),
                ..Default::default()
            };
            // velocities: the last three arrays named vx, vy, vz
            let vel = |tag: &str| {
                sb.arrays
                    .iter()
                    .rev()
                    .find(|(t, _)| t == tag)
                    .map_or(0.0, |(_, a)| a.get(k))
            };
            s.vel = V3::new(vel("vx"), vel("vy"), vel("vz"));
            for (tag, a) in &sb.arrays {
                let known = matches!(
                    tag.as_str(),
                    "x" | "y"
                        | "z"
                        | "m"
                        | "h"
                        | "hsoft"
                        | "maccreted"
                        | "spinx"
                        | "spiny"
                        | "spinz"
                        | "tlast"
                        | "mdotav"
                        | "mprev"
                        | "tbirth"
                        | "vx"
                        | "vy"
                        | "vz"
                );
                if !known {
                    s.extra.push((tag.clone(), a.get(k)));
                }
            }
            st.sinks.push(s);
        }
    }
    Ok(st)
}
