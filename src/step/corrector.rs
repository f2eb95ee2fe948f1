//! Phantom's leapfrog corrector (step_leapfrog): the closing ½ kick and the iterations on
//! `tolv` for the velocity-dependent forces, shared by the steps with and without sinks.

use super::Engine;
use crate::error::Result;
use crate::params::Params;
use crate::particles::V3;
use crate::physics::Physics;
use crate::state::State;
use rayon::prelude::*;

/// Phantom's maxits: corrector iterations before a run is stopped as not converging.
const MAX_TOLV_ITERATIONS: usize = 30;

impl Engine {
    /// The second half of either step, once everything has drifted to the new time (called
    /// with the integration timer running, left running): the guard on the drifted state (no
    /// tree is built over positions that are not numbers), the predictor, the derivatives at
    /// the new positions, and the corrector.
    pub(super) fn new_forces_and_correct(
        &mut self,
        st: &mut State,
        prm: &Params,
        ph: &Physics,
        active: &[bool],
        dt: f64,
    ) -> Result<()> {
        self.timers.stop(crate::timing::Pass::Integrate);
        self.agreed(super::guard::check(st, super::guard::Stage::Integrate))?;
        self.predict(st, prm, ph, dt, None);
        self.derivs(st, prm, ph)?;
        self.timers.start();
        // (distributed, a halo chosen again in the density pass changes the local particles:
        // the live ones among them, as the step's caller takes them)
        let now: Vec<bool>;
        let active = if active.len() == st.parts.len() {
            active
        } else {
            now = (0..st.parts.len())
                .map(|i| st.parts.is_live_gas(i))
                .collect();
            &now
        };
        self.corrector(st, prm, ph, active, dt)
    }

    /// Phantom's leapfrog corrector (step_leapfrog): the closing ½ kick; then, while the new
    /// velocities differ from the predicted v* the forces were computed with by more than
    /// `tolv` (err = max|v − v*|² / √⟨v²⟩, Phantom's measure; viscosity is velocity-dependent),
    /// the forces again with the new velocities as v* (no density pass: Phantom's derivs with
    /// icall = 2) and the kick again, at most [`MAX_TOLV_ITERATIONS`] times. `tolv` ≥ 100
    /// turns the check off, as in Phantom. The first error sets the `tolv` step limit.
    ///
    /// Where Phantom stops the run when the iterations do not converge, the step is kept as it
    /// is once the error stops falling (the fixed-point iteration is not contracting: ½dt
    /// ∂a/∂v ≥ 1 somewhere, seen at sink formation at low N, where the next step, shortened by
    /// the first error, recovers); such steps are counted
    /// ([`Engine::tolv_unconverged`]) and reported at the end of the run.
    pub(super) fn corrector(
        &mut self,
        st: &mut State,
        prm: &Params,
        ph: &Physics,
        active: &[bool],
        dt: f64,
    ) -> Result<()> {
        let hdt = 0.5 * dt;
        let check = prm.tolv < 1e2;
        if check {
            self.vpred.clone_from(&st.parts.vel);
        }
        self.closing_kick(st, ph, active, hdt);
        if !check {
            return Ok(());
        }
        let mut last = f64::INFINITY;
        for its in 1..=MAX_TOLV_ITERATIONS {
            let err = velocity_error(self, &st.parts.vel, &self.vpred, active);
            if its == 1 {
                (self.tolv_err, self.tolv_dt) = (err, dt);
            }
            if err < prm.tolv {
                return Ok(());
            }
            if err >= last || its == MAX_TOLV_ITERATIONS {
                if self.tolv_unconverged.0 == 0 {
                    self.tolv_unconverged.1 = (st.time, err);
                }
                self.tolv_unconverged.0 += 1;
                return Ok(());
            }
            last = err;
            self.vpred.clone_from(&st.parts.vel);
            self.forces(st, prm, ph)?;
            self.closing_kick(st, ph, active, hdt);
            self.tolv_iterations += 1;
        }
        Ok(())
    }

    /// The closing ½ kick of KDK: v = v½ + a hdt (and u likewise) for the moving particles,
    /// from the new SPH accelerations.
    pub(super) fn closing_kick(&self, st: &mut State, ph: &Physics, active: &[bool], hdt: f64) {
        let p = &mut st.parts;
        let d = &st.derived;
        p.vel.par_iter_mut().enumerate().for_each(|(i, v)| {
            if active[i] {
                *v = self.vhalf[i] + d.acc[i] * hdt;
            }
        });
        if ph.energy {
            p.u.par_iter_mut().enumerate().for_each(|(i, u)| {
                if active[i] {
                    *u = self.uhalf[i] + d.dudt[i] * hdt;
                }
            });
        }
    }
}

/// Phantom's velocity error of a corrector: max over moving particles of |v − v*|², over the
/// root mean square of |v| (0 when nothing moves); fixed-order sums (distributed: over every
/// rank's own particles, as one rank).
fn velocity_error(eng: &Engine, v: &[V3], vpred: &[V3], active: &[bool]) -> f64 {
    let n = v.len();
    let range = eng.dist.as_ref().map_or(0..n, |d| d.own());
    let mut errmax = range
        .clone()
        .into_par_iter()
        .filter(|&i| active[i])
        .map(|i| (v[i] - vpred[i]).norm_squared())
        .reduce(|| 0.0, f64::max);
    let mut np = active[range].iter().filter(|&&a| a).count();
    let f = |i: usize| [if active[i] { v[i].norm_squared() } else { 0.0 }];
    let v2 = match eng.sums_across(f) {
        Some(parts) => {
            let c = crate::ranks::world();
            let mut m = [-errmax];
            crate::domains::comm::Collective::min_f64(c, &mut m);
            errmax = -m[0];
            let mut k = [np as u64];
            crate::domains::comm::Collective::sum_u64(c, &mut k);
            np = k[0] as usize;
            crate::parallel::total(&parts)
        }
        None => crate::parallel::det_sum(n, |i| f(i)[0]),
    };
    let v2mean = if np > 0 { v2 / np as f64 } else { 0.0 };
    if v2mean > f64::MIN_POSITIVE {
        errmax / v2mean.sqrt()
    } else {
        0.0
    }
}
