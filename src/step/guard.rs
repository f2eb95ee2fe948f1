//! Guards against a run that has gone wrong: after each pass of a step, a scan for the first
//! particle whose values are no longer physical (non-finite, or ρ, h ≤ 0, u < 0), named with
//! the quantity and the pass, so the run can stop with a diagnosis and a crash dump instead of
//! carrying NaN forward. One pass over a few arrays: a fraction of a percent of a step.

use crate::error::{Error, Result};
use crate::parallel::SMALL_JOB;
use crate::particles::V3;
use crate::state::State;
use crate::tree::active::ActiveSet;
use rayon::prelude::*;

/// Where in the step a check runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// After the h–ρ solve and the equation of state.
    Density,
    /// After the SPH forces (pressure, viscosity) and self-gravity.
    Force,
    /// After the kicks and drifts.
    Integrate,
}

impl Stage {
    fn name(self) -> &'static str {
        match self {
            Stage::Density => "density",
            Stage::Force => "force",
            Stage::Integrate => "integrate",
        }
    }
}

/// The first bad value of particle i, if any: (quantity, value).
fn bad_value(st: &State, stage: Stage, i: usize) -> Option<(&'static str, String)> {
    let p = &st.parts;
    let d = &st.derived;
    if p.h[i] <= 0.0 && p.h[i].is_finite() {
        // accreted (h < 0) particles are not followed
        return None;
    }
    let v3 = |v: &V3| v.iter().all(|x| x.is_finite());
    let show3 = |v: &V3| format!("({:e}, {:e}, {:e})", v[0], v[1], v[2]);
    let scal = |name: &'static str, x: Option<&f64>, min_ok: fn(f64) -> bool| {
        x.filter(|x| !(x.is_finite() && min_ok(**x)))
            .map(|x| (name, format!("{x:e}")))
    };
    let positive = |x: f64| x > 0.0;
    let nonneg = |x: f64| x >= 0.0;
    let any = |_: f64| true;
    match stage {
        Stage::Density => scal("h", p.h.get(i), positive)
            .or_else(|| scal("rho", d.rho.get(i), positive))
            .or_else(|| scal("omega (grad-h term)", d.omega.get(i), positive))
            .or_else(|| scal("pressure", d.pressure.get(i), nonneg))
            .or_else(|| scal("sound speed", d.cs.get(i), nonneg)),
        Stage::Force => d
            .acc
            .get(i)
            .filter(|a| !v3(a))
            .map(|a| ("acceleration", show3(a)))
            .or_else(|| scal("du/dt", d.dudt.get(i), any)),
        Stage::Integrate => {
            if !v3(&p.pos[i]) {
                Some(("position", show3(&p.pos[i])))
            } else if !v3(&p.vel[i]) {
                Some(("velocity", show3(&p.vel[i])))
            } else {
                scal("u", p.u.get(i), nonneg)
            }
        }
    }
}

/// Whether particle i's values after `stage` are physical: the test of [`bad_value`] in plain
/// comparisons (no message built), for the scan over every particle.
#[inline(always)]
fn fine(st: &State, stage: Stage, i: usize) -> bool {
    let p = &st.parts;
    let d = &st.derived;
    let h = p.h[i];
    if h <= 0.0 && h.is_finite() {
        return true;
    }
    let pos_ok = |x: Option<&f64>| x.is_none_or(|x| x.is_finite() && *x > 0.0);
    let nonneg_ok = |x: Option<&f64>| x.is_none_or(|x| x.is_finite() && *x >= 0.0);
    let v3 = |v: &V3| v[0].is_finite() & v[1].is_finite() & v[2].is_finite();
    match stage {
        Stage::Density => {
            h.is_finite()
                && h > 0.0
                && pos_ok(d.rho.get(i))
                && pos_ok(d.omega.get(i))
                && nonneg_ok(d.pressure.get(i))
                && nonneg_ok(d.cs.get(i))
        }
        Stage::Force => d.acc.get(i).is_none_or(v3) && d.dudt.get(i).is_none_or(|x| x.is_finite()),
        Stage::Integrate => v3(&p.pos[i]) && v3(&p.vel[i]) && nonneg_ok(p.u.get(i)),
    }
}

/// Check every particle after `stage`; the error names the first bad particle (by its original
/// index), the quantity, its value and the pass.
pub fn check(st: &State, stage: Stage) -> Result<()> {
    check_set(st, stage, None)
}

/// [`check`] of the particles of an active set alone (individual timesteps): only they were
/// updated, and what the others hold now (drifted, predicted) follows by finite steps from
/// values checked when they were last updated.
pub fn check_set(st: &State, stage: Stage, active: Option<&ActiveSet>) -> Result<()> {
    let n = st.parts.len();
    // (a plain scan first, without building messages)
    let bad = match active {
        None => first_bad(st, stage, (0..n).into_par_iter()),
        // (a few hundred particles are checked faster on one thread than woken on two)
        Some(a) => first_bad(
            st,
            stage,
            a.list
                .par_iter()
                .with_min_len(SMALL_JOB)
                .map(|&i| i as usize),
        ),
    };
    let Some(i) = bad else {
        for (k, s) in st.sinks.iter().enumerate() {
            if !(v3ok(&s.pos) && v3ok(&s.vel) && s.mass.is_finite()) {
                return Err(Error::Run(format!(
                    "sink {} has a non-finite position, velocity or mass after the {} pass at t = {:e}",
                    k + 1,
                    stage.name(),
                    st.time
                )));
            }
        }
        return Ok(());
    };
    let (what, value) = bad_value(st, stage, i).unwrap_or(("?", String::new()));
    let p = &st.parts;
    Err(Error::Run(format!(
        "{what} = {value} for particle {} after the {} pass at t = {:e} (x = ({:e}, {:e}, {:e}), h = {:e})",
        p.iorig[i],
        stage.name(),
        st.time,
        p.pos[i][0],
        p.pos[i][1],
        p.pos[i][2],
        p.h[i]
    )))
}

/// The first particle among `idx` that fails the check after `stage`, if any.
fn first_bad<I>(st: &State, stage: Stage, idx: I) -> Option<usize>
where
    I: IndexedParallelIterator<Item = usize> + Clone,
{
    if idx.clone().with_min_len(1024).all(|i| fine(st, stage, i)) {
        return None;
    }
    idx.find_first(|&i| bad_value(st, stage, i).is_some())
}

fn v3ok(v: &V3) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Why the run stops when the step falls below the floor `dtmin`: the particle and criterion
/// that set it, with what that criterion reads.
pub fn dt_floor_message(
    st: &State,
    sink: &crate::sinks::SinkParams,
    (dt, who, why): (f64, usize, &str),
    floor: f64,
) -> String {
    let p = &st.parts;
    let d = &st.derived;
    let mut s = format!(
        "timestep dt = {dt:.3e} fell below dtmin = {floor:.3e} at t = {:e}: set by the {why} criterion of particle {}",
        st.time,
        p.iorig.get(who).copied().unwrap_or(-1)
    );
    if who < p.len() {
        let get = |v: &Vec<f64>| v.get(who).map_or("-".to_string(), |x| format!("{x:.3e}"));
        s += &format!(
            " (h = {:.3e}, rho = {}, v_sig = {}, |a| = {}",
            p.h[who],
            get(&d.rho),
            get(&d.vsigmax),
            d.acc
                .get(who)
                .map_or("-".to_string(), |a| format!("{:.3e}", a.norm()))
        );
        if let Some(u) = p.u.get(who) {
            s += &format!(", u = {u:.3e}, du/dt = {}", get(&d.dudt));
        }
        s += ")";
        if let Some(h) = sink_gap(st, sink, who) {
            s += &h;
        }
    }
    s + "; raise dtmin in the .in only if such steps are expected"
}

/// Why collapsing gas may find no sink to stop it: nearer an existing sink than `r_crit` (no
/// new sink may form there) yet outside its accretion radius, or dense enough for a new sink
/// that the creation checks refuse.
pub fn sink_gap(st: &State, sink: &crate::sinks::SinkParams, who: usize) -> Option<String> {
    let p = &st.parts;
    if !sink.create || !p.is_live_gas(who) {
        return None;
    }
    let near = st
        .sinks
        .iter()
        .enumerate()
        .filter(|(_, s)| s.mass > 0.0)
        .map(|(k, s)| (k, (s.pos - p.pos[who]).norm(), s.h_acc))
        .min_by(|a, b| a.1.total_cmp(&b.1));
    if let Some((k, d, h_acc)) = near
        && d < sink.r_crit
        && d > h_acc
    {
        return Some(format!(
            "; it lies {d:.3e} from sink {}: inside r_crit = {:.3e} (no new sink may form there) but outside that sink's h_acc = {h_acc:.3e}, so nothing stops its collapse: lower r_crit or raise h_acc in the .in",
            k + 1,
            sink.r_crit
        ));
    }
    let rho = st.derived.rho.get(who).copied().unwrap_or(0.0);
    (rho > sink.rho_crit).then(|| {
        "; it is above rho_crit_cgs but no sink formed: iverbose = 2 logs which creation check fails"
            .to_string()
    })
}

/// In a periodic direction the neighbour search takes the nearest image of each particle, which
/// is right only while the kernel support (radkern × h) is under half the box: a particle whose
/// h has grown past that (gas expanding into a void of a thin periodic box) would get forces
/// that are no longer equal and opposite. Stop, naming it, rather than run on wrongly.
pub fn check_periodic_support(st: &State, radkern: f64) -> Result<()> {
    let dom = &st.domain;
    let half: Vec<(usize, f64)> = (0..3)
        .filter(|&k| dom.periodic[k])
        .map(|k| (k, 0.5 * (dom.max[k] - dom.min[k])))
        .collect();
    if half.is_empty() {
        return Ok(());
    }
    let p = &st.parts;
    let lim = half.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
    // the largest h first, by chunks that vectorise (rayon's find_first pays its early-exit
    // test on every element: 2 ms a call on 10⁵ particles, once per individual substep);
    // the first offender is looked for only when there is one
    let hmax =
        p.h.par_chunks(crate::parallel::CHUNK)
            .map(|c| c.iter().fold(0.0f64, |m, &h| m.max(h)))
            .reduce(|| 0.0, f64::max);
    if radkern * hmax < lim {
        return Ok(());
    }
    let bad = (0..p.len())
        .into_par_iter()
        .find_first(|&i| radkern * p.h[i] >= lim);
    let Some(i) = bad else {
        return Ok(());
    };
    let (k, l) = half
        .iter()
        .copied()
        .find(|x| x.1 == lim)
        .unwrap_or((0, lim));
    Err(Error::Run(format!(
        "particle {} has a kernel support {radkern} h = {:.4e} beyond half the periodic box in {} ({:.4e}) at t = {:e}: its nearest-image neighbours miss the other images (too few particles across the box, or gas thinning into a void); widen the box or add particles in that direction",
        p.iorig[i],
        radkern * p.h[i],
        ["x", "y", "z"][k],
        l,
        st.time
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::Domain;
    use crate::eos::Eos;
    use crate::particles::Particles;
    use crate::sinks::SinkParams;
    use crate::units::Units;

    fn state() -> State {
        let mut p = Particles::default();
        p.massoftype[0] = 1.0;
        for k in 0..10 {
            p.push(V3::new(k as f64, 0.0, 0.0), V3::zeros(), 1.0, 1);
        }
        p.iorig = (1..=10).collect();
        let units = Units {
            udist: 1.0,
            umass: 1.0,
            utime: 1.0,
        };
        let mut st = State::new(p, Domain::open(), units, Eos::Isothermal { cs2: 1.0 }, 1.2);
        st.derived.rho = vec![1.0; 10];
        st.derived.omega = vec![1.0; 10];
        st.derived.acc = vec![V3::zeros(); 10];
        st
    }

    #[test]
    fn names_the_particle_the_quantity_and_the_pass() {
        let mut st = state();
        assert!(check(&st, Stage::Density).is_ok());
        st.derived.rho[3] = -2.0;
        let e = check(&st, Stage::Density).unwrap_err().to_string();
        assert!(
            e.starts_with("rho = -2e0 for particle 4 after the density pass"),
            "{e}"
        );
        st.derived.acc[6][1] = f64::NAN;
        let e = check(&st, Stage::Force).unwrap_err().to_string();
        assert!(
            e.contains("acceleration") && e.contains("particle 7"),
            "{e}"
        );
        st.parts.vel[2][0] = f64::INFINITY;
        let e = check(&st, Stage::Integrate).unwrap_err().to_string();
        assert!(e.contains("velocity") && e.contains("particle 3"), "{e}");
        // accreted particles (h < 0) are not followed
        let mut st = state();
        st.parts.h[5] = -1.0;
        st.derived.rho[5] = f64::NAN;
        assert!(check(&st, Stage::Density).is_ok());
    }

    /// A step below dtmin near a sink says why no sink stops the collapse: inside r_crit of a
    /// sink but outside its h_acc; or above rho_crit with the creation checks failing.
    #[test]
    fn the_dt_floor_names_the_gap_between_h_acc_and_r_crit() {
        let mut st = state();
        st.sinks.push(crate::particles::Sink {
            mass: 1.0,
            h_acc: 1.5,
            ..Default::default()
        });
        let sp = crate::sinks::SinkParams {
            create: true,
            rho_crit: 0.5,
            h_acc: 1.5,
            r_crit: 3.0,
            f_acc: 0.8,
            h_soft_sinkgas: 0.0,
            h_soft_sinksink: 0.0,
            debug: false,
        };
        // particle 3 (index 2) is 2 from the sink at the origin: in the gap
        let m = dt_floor_message(&st, &sp, (1e-9, 2, "force"), 1e-6);
        assert!(
            m.contains("lies 2.000e0 from sink 1") && m.contains("lower r_crit"),
            "{m}"
        );
        // particle 6 (index 5) is 5 away, beyond r_crit: dense enough for a sink, none formed
        let m = dt_floor_message(&st, &sp, (1e-9, 5, "force"), 1e-6);
        assert!(m.contains("iverbose = 2"), "{m}");
        // without sink creation, no hint
        let m = dt_floor_message(
            &st,
            &SinkParams {
                create: false,
                ..sp
            },
            (1e-9, 2, "force"),
            1e-6,
        );
        assert!(!m.contains("r_crit") && !m.contains("iverbose"), "{m}");
    }
}
