//! Spheres of particles: a close-packed lattice cut to a sphere, then stretch-mapped radially so
//! that the enclosed mass follows the wanted profile (a lattice rather than random placement,
//! which would seed noise).

use super::lattice::{close_packed, dy_of, dz_of};
use crate::particles::V3;
use crate::rng::XorShift;

/// About `n` points on a close-packed lattice inside the unit sphere.
pub fn lattice_ball(n: usize) -> Vec<V3> {
    // number density √2/dx³ times the ball's volume 4π/3 = n
    let dx = (4.0 * std::f64::consts::PI * 2f64.sqrt() / (3.0 * n as f64)).cbrt();
    let nx = (2.0 / dx).ceil() as usize + 2;
    let ny = (2.0 / dy_of(dx)).ceil() as usize + 2;
    let nz = (2.0 / dz_of(dx)).ceil() as usize + 2;
    let min = V3::new(
        -(nx as f64) * dx / 2.0,
        -(ny as f64) * dy_of(dx) / 2.0,
        -(nz as f64) * dz_of(dx) / 2.0,
    );
    close_packed(min, nx, ny, nz, dx)
        .into_iter()
        .filter(|x| x.norm() < 1.0)
        .collect()
}

/// Stretch-map points of a uniform unit ball so that the mass fraction inside radius r is
/// `mfrac(r / R)`, for a sphere of radius R: a point at uniform radius s (mass fraction s³)
/// moves to the r with mfrac(r/R) = s³, found by bisection.
pub fn stretch_map(points: &mut [V3], radius: f64, mfrac: impl Fn(f64) -> f64) {
    for p in points.iter_mut() {
        let s = p.norm();
        if s == 0.0 {
            continue;
        }
        let target = s * s * s;
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if mfrac(mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        *p *= 0.5 * (lo + hi) * radius / s;
    }
}

/// `n` gas particles of total mass 1 placed at random (rejection sampling) in the unit sphere,
/// h from the mean density, reordered along a kd-tree that is returned refitted — the test
/// and benchmark set for gravity (random, so not for SPH runs).
pub fn random_uniform_sphere(
    n: usize,
    seed: u64,
) -> (crate::particles::Particles, crate::tree::Tree) {
    use crate::particles::{IGAS, Particles};
    let mut rng = XorShift(seed);
    let mut p = Particles::default();
    p.massoftype[0] = 1.0 / n as f64;
    let h = 1.2 * (p.massoftype[0] / (3.0 / (4.0 * std::f64::consts::PI))).cbrt();
    while p.len() < n {
        let x = V3::new(
            2.0 * rng.next_f64() - 1.0,
            2.0 * rng.next_f64() - 1.0,
            2.0 * rng.next_f64() - 1.0,
        );
        if x.norm() < 1.0 {
            p.push(x, V3::zeros(), h, IGAS);
        }
    }
    let (mut tree, order) = crate::tree::Tree::build(&p.pos);
    p.permute(&order);
    tree.refit(&p.pos, &p.h);
    (p, tree)
}
