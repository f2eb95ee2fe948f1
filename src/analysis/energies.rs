//! Energy ratios of a cloud (`sph analyse energies`): α = E_therm/|E_grav| and β = E_rot/|E_grav|
//! with E_rot = L²/(2I) of the net rotation about the total angular-momentum axis through the
//! centre of mass, E_kin, and E_kin/|E_grav|. E_grav is Σ poten when the dump stores it (ours
//! and Phantom's, sink–gas part included in ours), else the softened tree gravity of the
//! particles; E_therm is Σ m u (adiabatic) or Σ (3/2) m P/ρ.

use crate::particles::Particles;
use crate::state::State;

#[derive(Clone, Copy, Debug)]
pub struct Energies {
    pub time: f64,
    pub ekin: f64,
    pub etherm: f64,
    pub egrav: f64,
    pub erot: f64,
}

impl Energies {
    pub fn alpha(&self) -> f64 {
        self.etherm / self.egrav.abs()
    }
    pub fn beta(&self) -> f64 {
        self.erot / self.egrav.abs()
    }
    pub fn virial(&self) -> f64 {
        self.ekin / self.egrav.abs()
    }
}

/// The live gas of a state, as its own particle set (accreted particles left out).
fn live_gas(st: &State) -> Particles {
    let p = &st.parts;
    let mut q = Particles {
        massoftype: p.massoftype,
        ..Default::default()
    };
    for i in 0..p.len() {
        if p.is_live_gas(i) {
            q.push(p.pos[i], p.vel[i], p.h[i], p.itype[i]);
        }
    }
    q
}

pub fn energies(st: &State) -> Energies {
    let p = &st.parts;
    let g = st.units.g_code();
    let mut ekin = 0.0;
    let mut etherm = 0.0;
    for i in 0..p.len() {
        if !p.is_live_gas(i) {
            continue;
        }
        let m = p.mass(i);
        ekin += 0.5 * m * p.vel[i].norm_squared();
        let u = p.u.get(i).copied().unwrap_or(0.0);
        etherm += if st.eos.has_u() {
            m * u
        } else {
            let rho = st.rho_from_h(i);
            1.5 * m * st.eos.pressure_cs(rho, u).0 / rho
        };
    }
    for s in &st.sinks {
        ekin += 0.5 * s.mass * s.vel.norm_squared();
    }
    let stored: f64 = st.derived.poten.iter().sum();
    let egrav = if st.derived.poten.len() == p.len() && stored != 0.0 {
        stored
    } else {
        let mut gas = live_gas(st);
        let (mut tree, order) = crate::tree::Tree::build(&gas.pos);
        gas.permute(&order);
        tree.refit(&gas.pos, &gas.h);
        let (mut acc, mut pot) = (Vec::new(), Vec::new());
        crate::gravity::fmm::softened(&gas, &tree, 0.5, g, &mut acc, &mut pot);
        (0..gas.len()).map(|i| 0.5 * gas.mass(i) * pot[i]).sum()
    };
    let gas = live_gas(st);
    let erot = if gas.is_empty() {
        0.0
    } else {
        crate::astro::erot(&gas)
    };
    Energies {
        time: st.time,
        ekin,
        etherm,
        egrav,
        erot,
    }
}

/// `sph analyse energies DUMP...`: one line per dump, and the same as CSV in `out` if given.
pub fn report(
    dumps: &[std::path::PathBuf],
    out: Option<&std::path::Path>,
) -> crate::error::Result<String> {
    let mut text = String::from(
        "dump                           time          E_kin        E_therm        E_grav         E_rot     alpha      beta   E_kin/|E_grav|\n",
    );
    let mut csv = String::from("dump,time,ekin,etherm,egrav,erot,alpha,beta,ekin_over_egrav\n");
    for d in dumps {
        let st = crate::io::snapshot::read_state(d)?;
        let e = energies(&st);
        let name = d.display().to_string();
        let v = [
            e.time,
            e.ekin,
            e.etherm,
            e.egrav,
            e.erot,
            e.alpha(),
            e.beta(),
            e.virial(),
        ];
        text += &format!("{name:<24}");
        for (k, x) in v.iter().enumerate() {
            // energies and β (often small) in e-format, α and E_kin/|E_grav| fixed
            text += &match k {
                0..=4 => format!(" {x:13.6e}"),
                6 => format!(" {x:9.3e}"),
                _ => format!(" {x:9.4}"),
            };
        }
        text.push('\n');
        csv += &name;
        for x in v {
            csv += &format!(",{x:e}");
        }
        csv.push('\n');
    }
    text += "(code units; E_rot = L^2/2I of the net rotation about the angular-momentum axis)\n";
    if let Some(o) = out {
        crate::io::atomic::write(o, csv.as_bytes())?;
        text += &format!("wrote {}\n", o.display());
    }
    Ok(text)
}
