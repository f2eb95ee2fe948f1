//! Analysis of runs (ours and Phantom's): accretion rates, discs, energy ratios, and the
//! `sph plot` figures (Jeans mass, density profiles, sink histories, .ev columns).

pub mod accretion;
pub mod disc;
pub mod energies;
pub mod evplot;
pub mod imf;
pub mod imfplot;
pub mod jeans;
pub mod profile;
pub mod sinkplot;
