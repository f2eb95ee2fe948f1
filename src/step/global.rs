//! The global-timestep step without sinks: kick–drift–kick in Phantom's form (physics.md
//! "Time stepping"; Price et al. 2018 eqs. 70–73), every live particle on the same dt. With
//! sinks the step is substeps.rs's; both share the passes (`Engine::derivs`), the predictor
//! and the corrector (corrector.rs).

use super::guard::{self, Stage};
use super::{Engine, sum_ma2};
use crate::error::Result;
use crate::params::Params;
use crate::particles::V3;
use crate::physics::Physics;
use crate::state::State;
use crate::timing::Pass;
use rayon::prelude::*;

impl Engine {
    /// Advance the state by dt (derivatives must be current on entry and are current on exit).
    /// With sinks (present or allowed to form) the step is [`Engine::step_with_sinks`].
    pub fn step(&mut self, st: &mut State, prm: &Params, ph: &Physics, dt: f64) -> Result<()> {
        if ph.sinks {
            return self.step_with_sinks(st, prm, ph, dt);
        }
        self.rebuild(st);
        self.timers.start();
        let ma2_old = if ph.energy { sum_ma2(self, st) } else { 0.0 };
        let hdt = 0.5 * dt;
        let n = st.parts.len();
        let p = &mut st.parts;
        let d = &st.derived;
        let dom = &st.domain;
        self.vhalf.resize(n, V3::zeros());
        let active: Vec<bool> = (0..n).map(|i| p.is_live_gas(i)).collect();
        // kick ½, drift, predict v*
        p.vel
            .par_iter_mut()
            .zip(p.pos.par_iter_mut())
            .zip(self.vhalf.par_iter_mut())
            .enumerate()
            .for_each(|(i, ((v, x), vh))| {
                if !active[i] {
                    *vh = *v;
                    return;
                }
                *vh = *v + d.acc[i] * hdt;
                *x += *vh * dt;
                dom.wrap(x);
                *v = *vh + d.acc[i] * hdt;
            });
        if ph.energy {
            self.uhalf.resize(n, 0.0);
            p.u.par_iter_mut()
                .zip(self.uhalf.par_iter_mut())
                .enumerate()
                .for_each(|(i, (u, uh))| {
                    if !active[i] {
                        *uh = *u;
                        return;
                    }
                    *uh = *u + d.dudt[i] * hdt;
                    *u = *uh + d.dudt[i] * hdt;
                });
        }
        st.time += dt;
        self.new_forces_and_correct(st, prm, ph, &active, dt)?;
        if ph.energy {
            let e = self.totals(st);
            let scale = (e.ekin + e.etherm + e.epot.abs()).max(1e-300);
            self.last_energy_err = 0.125 * dt * dt * (sum_ma2(self, st) - ma2_old).abs() / scale;
            self.last_dt = dt;
        }
        self.timers.stop(Pass::Integrate);
        self.agreed(guard::check(st, Stage::Integrate))
    }
}
