//! Sink particles as Phantom has them (Bate, Bonnell & Price 1995; Price et al. 2018 §2.8):
//! gravity between sinks and gas ([`gravity`]), accretion of bound gas ([`accrete`]), creation
//! from collapsing gas ([`create`]) and the per-sink text output ([`output`]).

pub mod accrete;
pub mod create;
pub mod gravity;

use crate::params::Params;
use crate::units::Units;

/// Sink settings in code units, from the `.in` keys of the same names.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SinkParams {
    /// `icreate_sinks > 0`: new sinks may form.
    pub create: bool,
    /// Creation density threshold (`rho_crit_cgs`), code units.
    pub rho_crit: f64,
    /// Accretion radius of new sinks (`h_acc`).
    pub h_acc: f64,
    /// No new sink closer than this to an existing one (`r_crit`).
    pub r_crit: f64,
    /// Inside `f_acc·h_acc` gas is accreted without checks.
    pub f_acc: f64,
    /// Softening of sink–gas gravity for new sinks (0: plain 1/r²).
    pub h_soft_sinkgas: f64,
    /// Softening of sink–sink gravity (0: plain 1/r²).
    pub h_soft_sinksink: f64,
    /// Log why candidates failed (`iverbose ≥ 2`, Phantom's "debug").
    pub debug: bool,
}

impl SinkParams {
    pub fn from_params(p: &Params, units: &Units) -> SinkParams {
        SinkParams {
            create: p.icreate_sinks > 0,
            rho_crit: p.rho_crit_cgs / units.unit_density(),
            h_acc: p.h_acc,
            r_crit: p.r_crit,
            f_acc: p.f_acc,
            h_soft_sinkgas: p.h_soft_sinkgas,
            h_soft_sinksink: p.h_soft_sinksink,
            debug: p.iverbose >= 2,
        }
    }
}
