//! Analysis of runs (ours and Phantom's): accretion rates from sink files.

pub mod accretion;
pub mod disc;
pub mod energies;
