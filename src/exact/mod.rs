//! Analytic solutions the engine is verified against.

pub mod riemann;
pub mod sedov;
