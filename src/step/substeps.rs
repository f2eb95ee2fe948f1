//! The step with sinks: the sinks' pull integrated in substeps inside each kick–drift–kick step
//! (Phantom's step_leapfrog with step_extern; a reversible RESPA split, Tuckerman et al. 1992).
//! The SPH forces (pressure, viscosity, self-gravity) kick the gas by ½dt at each end of the
//! step; in between, substeps of dt_ext = C_force/√(max G M/r³) kick gas and sinks by the
//! sink–gas and sink–sink forces, drift them, and recompute those forces. The step itself is
//! then set by the gas's Courant and force criteria alone, as in Phantom, instead of by the
//! sinks' much shorter one.

use super::guard::{self, Stage};
use super::{Engine, sink_field};
use crate::error::Result;
use crate::params::Params;
use crate::particles::IGAS;
use crate::physics::Physics;
use crate::sinks::accrete::{MergeVel, accrete, hits, merge};
use crate::sinks::gravity::GasSums;
use crate::state::State;
use crate::timing::Pass;
use rayon::prelude::*;

impl Engine {
    pub(super) fn step_with_sinks(
        &mut self,
        st: &mut State,
        prm: &Params,
        ph: &Physics,
        dt: f64,
    ) -> Result<()> {
        // sink creation first, from the derivatives of the last step, as Phantom's evolve
        // loop does (ptmass_create before the step), so the sink file's first line holds the
        // sink after its first step of accretion, as Phantom's. Phantom then recomputes only
        // the sinks' field and kicks the gas with SPH forces that still hold the accreted
        // particles' pushes, whose reactions are gone: a one-off momentum error (1.5e-4 of
        // Σ m|v| measured at 16k particles). The derivatives are recomputed instead (one
        // evaluation per sink made), so momentum stays conserved to round-off; α is not
        // touched by it (hydro::switch).
        if ph.sink.create && st.gravity {
            self.timers.start();
            let made = self.try_create(st, prm, ph);
            self.timers.stop(Pass::Sinks);
            if made {
                self.rebuild(st);
                self.derivs(st, prm, ph)?;
            }
        }
        self.rebuild(st);
        self.timers.start();
        let hdt = 0.5 * dt;
        let n = st.parts.len();
        let active: Vec<bool> = (0..n).map(|i| st.parts.is_live_gas(i)).collect();
        // ½ kick of the gas by the SPH forces
        {
            let d = &st.derived;
            st.parts.vel.par_iter_mut().enumerate().for_each(|(i, v)| {
                if active[i] {
                    *v += d.acc[i] * hdt;
                }
            });
        }
        if ph.energy {
            self.uhalf.resize(n, 0.0);
            let d = &st.derived;
            st.parts
                .u
                .par_iter_mut()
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
        self.drift_with_sinks(st, prm, ph, dt);
        st.time += dt;
        // the velocities at the end of the drift are the conserved ones for the merge; the
        // predicted ones (for viscosity and the accretion criteria) add the SPH half kick
        self.vhalf.clear();
        self.vhalf.extend_from_slice(&st.parts.vel);
        self.sink_vhalf.clear();
        self.sink_vhalf.extend(st.sinks.iter().map(|s| s.vel));
        let active: Vec<bool> = (0..n).map(|i| st.parts.is_live_gas(i)).collect();
        {
            let d = &st.derived;
            st.parts.vel.par_iter_mut().enumerate().for_each(|(i, v)| {
                if active[i] {
                    *v += d.acc[i] * hdt;
                }
            });
        }
        // the closing ½ kick by the new SPH forces (the sinks feel no SPH force)
        self.new_forces_and_correct(st, prm, ph, &active, dt)?;
        for (k, s) in st.sinks.iter_mut().enumerate() {
            s.vel = self.sink_vhalf[k];
        }
        self.timers.stop(Pass::Integrate);
        self.agreed(guard::check(st, Stage::Integrate))
    }

    /// The drift of a step dt with the sinks' pull in substeps (kick ½ by the sinks' field,
    /// drift, accretion, new field, kick ½), the gas moving with the velocities in
    /// `st.parts.vel` (the SPH forces' half-kicked ones), shared by both integrators.
    pub(super) fn drift_with_sinks(&mut self, st: &mut State, prm: &Params, ph: &Physics, dt: f64) {
        let g = st.units.g_code();
        let mut done = 0.0;
        while done < dt {
            let dte = self.ext_timestep(st, prm);
            let mut ds = dte.min(dt - done);
            // no sliver of a substep at the end
            if dt - done - ds < 1e-9 * dt {
                ds = dt - done;
            }
            let hs = 0.5 * ds;
            self.kick_ext(st, hs);
            {
                super::drift(st, ds);
                for s in st.sinks.iter_mut() {
                    s.pos += s.vel * ds;
                }
            }
            // accretion at the drifted positions, every substep (as Phantom), before the
            // field there is computed: a particle does not swing unaccreted through a sink
            // during a long step; the merge conserves the momentum of the current velocities
            if !st.sinks.is_empty() {
                self.timers.start();
                self.refit(st);
                self.vhalf.clear();
                self.vhalf.extend_from_slice(&st.parts.vel);
                self.sink_vhalf.clear();
                self.sink_vhalf.extend(st.sinks.iter().map(|s| s.vel));
                if self.dist.is_some() {
                    self.accrete_across(st, ph, g);
                } else {
                    self.accreted += accrete(
                        &mut st.parts,
                        &mut st.sinks,
                        MergeVel {
                            gas_vh: &self.vhalf,
                            sink_vh: &mut self.sink_vhalf,
                        },
                        &self.tree,
                        &st.domain,
                        g,
                        &ph.sink,
                    );
                }
                for (k, s) in st.sinks.iter_mut().enumerate() {
                    s.vel = self.sink_vhalf[k];
                }
                self.timers.stop(Pass::Sinks);
            }
            self.timers.start();
            let across = self.dist.as_ref().map(super::distributed::Across);
            sink_field(
                &st.parts,
                &st.sinks,
                g,
                prm.h_soft_sinksink,
                &mut st.derived,
                (&mut self.sphi, &mut self.sinkfield),
                across.as_ref().map(|a| a as &dyn GasSums),
            );
            st.derived.sink_acc.clone_from(&self.sinkfield.acc);
            self.timers.stop(Pass::Sinks);
            self.kick_ext(st, hs);
            done += ds;
            self.substeps += 1;
        }
    }

    /// Accretion when distributed: each rank decides its own particles against the sinks
    /// as they are, every rank merges every hit in the global order into its copy of the
    /// sinks (so every copy stays the one-rank sinks), and each marks its own and its halo's
    /// accreted particles (collective).
    fn accrete_across(&mut self, st: &mut State, ph: &Physics, g: f64) {
        let Some(d) = &self.dist else { return };
        let (p, dom) = (&st.parts, &st.domain);
        let vh = &self.vhalf;
        let mut mine = hits(p, &st.sinks, vh, &self.tree, dom, g, &ph.sink, d.own());
        for h in &mut mine {
            h.i = d.global(h.i as usize);
        }
        let all = crate::domains::comm::all_gather(crate::ranks::world(), &mine);
        merge(&mut st.sinks, &mut self.sink_vhalf, &all);
        for h in &all {
            if let Some(k) = d.local_of(h.i) {
                st.parts.h[k] = -st.parts.h[k].abs();
            }
        }
        self.accreted += all.len();
    }

    /// Kick the moving gas and the sinks by the sinks' field for `h`.
    fn kick_ext(&self, st: &mut State, h: f64) {
        let d = &st.derived;
        let p = &mut st.parts;
        if d.ext_acc.len() == p.len() {
            let (itype, hs) = (&p.itype, &p.h);
            p.vel.par_iter_mut().enumerate().for_each(|(i, v)| {
                if itype[i] == IGAS && hs[i] > 0.0 {
                    *v += d.ext_acc[i] * h;
                }
            });
        }
        for (k, s) in st.sinks.iter_mut().enumerate() {
            if let Some(a) = d.sink_acc.get(k) {
                s.vel += *a * h;
            }
        }
    }
}
