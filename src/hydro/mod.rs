//! Hydrodynamics: the h–ρ solve (density.rs), the momentum and energy equations with artificial
//! viscosity and conductivity (force.rs), and the Cullen–Dehnen viscosity switch (switch.rs).

pub mod density;
pub mod force;
pub mod leaf;
pub mod select;
pub mod switch;
