//! Analytic solutions the engine is verified against.

pub mod noh;
pub mod riemann;
pub mod sedov;
