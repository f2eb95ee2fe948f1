//! Conservation watch: the `.ev` file carries the totals; this warns, once per quantity, when
//! the total energy of an adiabatic run without sinks drifts by more than `tol_energy` of its
//! initial value, or the linear momentum by more than `tol_momentum` of Σ m|v| (the scale on
//! which a momentum error matters). The initial values are the header's `etot_in` and
//! `totmom_in` (Phantom's conserv_in), so a restarted run is measured from the same start.
//! Fixed boundary particles (a shock tube's walls) hold the gas with their pressure and so
//! change its momentum physically: with them the momentum is not watched.

use crate::energies::{Census, Totals};
use crate::params::Params;
use crate::physics::Physics;
use crate::state::State;

#[derive(Default)]
pub struct Watch {
    warned_energy: bool,
    warned_momentum: bool,
}

impl Watch {
    /// Compare the totals now (`t`, with `c` those of the `.ev` row just written) with the
    /// initial ones; print a warning line the first time a tolerance is exceeded. Returns the
    /// warnings printed this call (for tests).
    pub fn check(
        &mut self,
        st: &State,
        t: &Totals,
        c: &Census,
        ph: &Physics,
        prm: &Params,
    ) -> Vec<String> {
        let mut said = Vec::new();
        let [_, e0, _, p0] = st.conserv_in;
        // energy is conserved by the equations only when it is followed (adiabatic) and no
        // sink takes it away
        if ph.energy && st.sinks.is_empty() && !self.warned_energy && e0 != 0.0 {
            let drift = (t.etot - e0).abs() / e0.abs();
            if drift > prm.tol_energy {
                self.warned_energy = true;
                said.push(format!(
                    "warning: total energy has drifted by {drift:.2e} of its initial {e0:.6e} at t = {:e} (tol_energy = {:.1e})",
                    st.time, prm.tol_energy
                ));
            }
        }
        if !self.warned_momentum && !c.walls() {
            let scale: f64 =
                c.sum_mv() + st.sinks.iter().map(|s| s.mass * s.vel.norm()).sum::<f64>();
            let drift = (t.totmom() - p0).abs();
            if scale > 0.0 && drift > prm.tol_momentum * scale {
                self.warned_momentum = true;
                said.push(format!(
                    "warning: |total momentum| has drifted by {:.2e} of sum m|v| at t = {:e} (tol_momentum = {:.1e})",
                    drift / scale,
                    st.time,
                    prm.tol_momentum
                ));
            }
        }
        for s in &said {
            eprintln!("{s}");
        }
        said
    }
}
