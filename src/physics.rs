//! Which passes a run needs, decided once at start-up (design.md "One step of the engine"): a pass
//! that is off costs nothing per step and its arrays are neither stored nor written.

use crate::params::Params;
use crate::state::State;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Physics {
    /// Evolve u with the energy equation (adiabatic EOS only).
    pub energy: bool,
    /// Artificial conductivity of u (adiabatic runs with α_u > 0).
    pub conductivity: bool,
    /// Evolve per-particle α with the switch (only when α_max > α_min).
    pub switch: bool,
    /// Tree self-gravity.
    pub gravity: bool,
    /// Sink passes (sinks exist or may form).
    pub sinks: bool,
    /// Sink settings (used only when `sinks`).
    pub sink: crate::sinks::SinkParams,
}

impl Physics {
    /// The passes a run needs; combinations sph cannot do correctly are refused.
    pub fn decide(st: &State, p: &Params) -> Result<Physics, String> {
        if st.gravity && st.domain.any_periodic() {
            return Err("self-gravity in a periodic box is not supported".into());
        }
        if st.gravity && p.kernel != crate::kernel::KernelKind::Cubic {
            return Err(
                "self-gravity is softened with the cubic kernel only; use kernel = cubic".into(),
            );
        }
        if p.icreate_sinks > 0 && !st.gravity {
            return Err("sink creation (icreate_sinks > 0) needs self-gravity".into());
        }
        if p.icreate_sinks > 0 && (p.h_acc <= 0.0 || p.f_acc <= 0.0 || p.f_acc > 1.0) {
            return Err(format!(
                "sink creation needs h_acc > 0 and 0 < f_acc <= 1 (h_acc = {}, f_acc = {})",
                p.h_acc, p.f_acc
            ));
        }
        if let Some(s) = st
            .sinks
            .iter()
            .find(|s| !(s.h_acc >= 0.0 && s.mass.is_finite()))
        {
            return Err(format!(
                "a sink has an invalid accretion radius or mass (h = {}, m = {})",
                s.h_acc, s.mass
            ));
        }
        let energy = st.eos.has_u();
        Ok(Physics {
            energy,
            conductivity: energy && p.alphau > 0.0,
            switch: p.switch_on(),
            gravity: st.gravity,
            sinks: !st.sinks.is_empty() || p.icreate_sinks > 0,
            sink: crate::sinks::SinkParams::from_params(p, &st.units),
        })
    }
}
