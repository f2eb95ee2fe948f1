//! The state of a simulation: particles, sinks, time, domain, units, EOS — everything a dump
//! holds — plus the derived per-particle quantities of the last derivative evaluation.

use crate::boundary::Domain;
use crate::eos::Eos;
use crate::particles::{Particles, Sink, V3};
use crate::units::Units;

#[derive(Clone, Debug)]
pub struct State {
    pub time: f64,
    pub parts: Particles,
    pub sinks: Vec<Sink>,
    pub domain: Domain,
    pub units: Units,
    pub eos: Eos,
    pub hfact: f64,
    /// Reference (mean) density of the setup, code units (Phantom's `rhozero`).
    pub rhozero: f64,
    /// P/ρ of the barotropic EOS's warm medium (the header's `polyk2`; 0 = none).
    pub polyk2: f64,
    /// Self-gravity on (from the scene, or `+grav` in a Phantom file id).
    pub gravity: bool,
    /// Before the first step of the run (the dump header's `get_conserv` = 1; −1 after).
    pub fresh_start: bool,
    /// Initial totals: mtot_in, etot_in, angtot_in, totmom_in.
    pub conserv_in: [f64; 4],
    /// Number of the dump this state was read from (Phantom's `idumpfile`).
    pub idumpfile: i64,
    pub derived: Derived,
}

/// Per-particle quantities from the last derivative evaluation (not evolved).
#[derive(Clone, Debug, Default)]
pub struct Derived {
    pub rho: Vec<f64>,
    pub omega: Vec<f64>,
    pub divv: Vec<f64>,
    pub curlv: Vec<V3>,
    /// The viscosity switch's target α_loc from the last density pass (hydro::switch); empty
    /// when the switch is off.
    pub alphaloc: Vec<f64>,
    pub pressure: Vec<f64>,
    pub cs: Vec<f64>,
    /// Hydrodynamic plus self-gravity acceleration (the SPH forces, as Phantom's fxyzu).
    pub acc: Vec<V3>,
    /// Acceleration of the gas by the sinks (runs with sinks; Phantom's fext), integrated in
    /// substeps inside each step.
    pub ext_acc: Vec<V3>,
    pub dudt: Vec<f64>,
    pub vsigmax: Vec<f64>,
    pub poten: Vec<f64>,
    /// Gravitational potential per unit mass (self-gravity plus sinks; runs with sinks only).
    pub phi: Vec<f64>,
    /// Per sink: total acceleration and its sink–sink part (for the sink files).
    pub sink_acc: Vec<V3>,
    pub sink_fss: Vec<V3>,
    /// Sink–sink potential energy.
    pub epot_ss: f64,
    /// Each particle's step with individual timesteps (the dump's `dt`, Phantom's; empty
    /// otherwise).
    pub dtstep: Vec<f64>,
}

/// `v[k] ← v[order[k]]` for an array that follows the particles through a reordering (left
/// alone unless it has one entry per particle: arrays a run does not use stay empty).
pub fn permute_per_particle<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
    if v.len() == order.len() {
        *v = order.iter().map(|&k| v[k as usize]).collect();
    }
}

/// Something done to each per-particle array in turn (every type the state's arrays have):
/// the one list of them is [`Particles::each_array`] and [`Derived::each_array`], so that
/// what follows the particles (a reordering, a move between ranks) misses none.
pub trait EachArray {
    fn each<T: Copy + Send + Sync>(&mut self, v: &mut Vec<T>);
}

/// [`permute_per_particle`] as an [`EachArray`].
struct Permute<'a>(&'a [u32]);

impl EachArray for Permute<'_> {
    fn each<T: Copy + Send + Sync>(&mut self, v: &mut Vec<T>) {
        permute_per_particle(v, self.0);
    }
}

impl Derived {
    pub fn permute(&mut self, order: &[u32]) {
        self.each_array(&mut Permute(order));
    }

    pub fn each_array(&mut self, f: &mut impl EachArray) {
        f.each(&mut self.rho);
        f.each(&mut self.omega);
        f.each(&mut self.divv);
        f.each(&mut self.alphaloc);
        f.each(&mut self.curlv);
        f.each(&mut self.pressure);
        f.each(&mut self.cs);
        f.each(&mut self.acc);
        f.each(&mut self.ext_acc);
        f.each(&mut self.dudt);
        f.each(&mut self.vsigmax);
        f.each(&mut self.poten);
        f.each(&mut self.phi);
        f.each(&mut self.dtstep);
    }
}

impl Particles {
    pub fn each_array(&mut self, f: &mut impl EachArray) {
        f.each(&mut self.pos);
        f.each(&mut self.vel);
        f.each(&mut self.h);
        f.each(&mut self.u);
        f.each(&mut self.alpha);
        f.each(&mut self.itype);
        f.each(&mut self.iorig);
    }
}

impl State {
    pub fn new(parts: Particles, domain: Domain, units: Units, eos: Eos, hfact: f64) -> Self {
        State {
            time: 0.0,
            parts,
            sinks: Vec::new(),
            domain,
            units,
            eos,
            hfact,
            rhozero: 0.0,
            polyk2: 0.0,
            gravity: false,
            fresh_start: true,
            conserv_in: [0.0; 4],
            idumpfile: 0,
            derived: Derived::default(),
        }
    }

    /// Density from h, as Phantom and Splash recover it: ρ = m (h_fact/|h|)³.
    pub fn rho_from_h(&self, i: usize) -> f64 {
        self.parts.mass(i) * (self.hfact / self.parts.h[i].abs()).powi(3)
    }
}
