//! `sph`: a smoothed particle hydrodynamics code for star formation that reads and writes
//! Phantom's files. See README.md for the user's view and `../shared/docs/design.md` for the
//! design.

pub mod analysis;
pub mod astro;
pub mod boundary;
pub mod cli;
pub mod domains;
pub mod energies;
pub mod eos;
pub mod error;
pub mod exact;
pub mod gravity;
pub mod hydro;
pub mod info;
pub mod io;
pub mod kernel;
pub mod lanes;
pub mod parallel;
pub mod params;
pub mod particles;
pub mod physics;
pub mod plot;
pub mod ranks;
pub mod render;
pub mod rng;
pub mod setup;
pub mod simulation;
pub mod sinks;
pub mod state;
pub mod step;
pub mod timing;
pub mod tree;
pub mod units;
pub mod watch;
