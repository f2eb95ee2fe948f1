//! Formulas of star formation that setups and analysis share: the free-fall time, the Jeans
//! mass, and the rotational energy of a cloud's net rotation.

use crate::particles::{Particles, V3};
use crate::units::{GG, sound_speed_cgs};

/// Free-fall time √(3π / (32 G ρ)), in the units of G and ρ.
pub fn free_fall_time(g: f64, rho: f64) -> f64 {
    (3.0 * std::f64::consts::PI / (32.0 * g * rho)).sqrt()
}

/// Jeans mass M_J = 5.46 (k T/(G μ m_u))^{3/2} ρ^{-1/2} in grams for ρ in g cm⁻³.
pub fn jeans_mass_cgs(t_kelvin: f64, mu: f64, rho_cgs: f64) -> f64 {
    5.46 * (sound_speed_cgs(t_kelvin, mu).powi(2) / GG).powf(1.5) / rho_cgs.sqrt()
}

/// Rotational energy L²/(2I) of the net rotation: L the angular momentum about the centre of
/// mass, I the moment of inertia about its axis (for solid-body rotation this is Σ ½ m v²; for
/// turbulence it counts only the net spin, not the random motions).
pub fn erot(p: &Particles) -> f64 {
    let (mut m, mut xc, mut vc) = (0.0, V3::zeros(), V3::zeros());
    for i in 0..p.len() {
        m += p.mass(i);
        xc += p.pos[i] * p.mass(i);
        vc += p.vel[i] * p.mass(i);
    }
    xc /= m;
    vc /= m;
    let mut l = V3::zeros();
    for i in 0..p.len() {
        l += (p.pos[i] - xc).cross(&(p.vel[i] - vc)) * p.mass(i);
    }
    if l.norm() == 0.0 {
        return 0.0;
    }
    let axis = l / l.norm();
    let mut inertia = 0.0;
    for i in 0..p.len() {
        let dx = p.pos[i] - xc;
        let rperp = dx - axis * dx.dot(&axis);
        inertia += p.mass(i) * rperp.norm_squared();
    }
    l.norm_squared() / (2.0 * inertia)
}
