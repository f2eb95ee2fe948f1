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

/// The close-packed ball Phantom's `set_sphere` builds when asked for `n` particles (its
/// `exactN` path, which the lab's r2sphere setup uses), in the unit sphere: the lattice is
/// face-centred cubic (layers stacked A, B, C: offset by dx/2 and dy/3 in turn), laid from the
/// corner (−1, −1, −1) of the enclosing cube, and its spacing is one of a discrete family,
/// dx = (4π/3)^⅓ 2^⅙ / n_x for integer n_x; Phantom takes the smallest n_x whose ball holds at
/// least `n` particles ("we will not use fewer than requested"), so 30 000 asked gives 32 799.
/// The same sites as Phantom's, so a run from `sph setup` starts from the particles a Phantom
/// user's would.
pub fn phantom_ball(n: usize) -> Vec<V3> {
    let cube_side = (4.0 * std::f64::consts::PI / 3.0).cbrt();
    let dx_of = |nx: usize| cube_side / nx as f64 * 2f64.sqrt().cbrt();
    let count = |nx: usize| {
        let mut c = 0usize;
        fcc_ball(dx_of(nx), |_| c += 1);
        c
    };
    // the ball holds about n_x³ sites: start there and step to the smallest n_x holding n
    let mut nx = ((n as f64).cbrt().round() as usize).max(1);
    if count(nx) >= n {
        while nx > 1 && count(nx - 1) >= n {
            nx -= 1;
        }
    } else {
        while count(nx) < n {
            nx += 1;
        }
    }
    let mut pts = Vec::new();
    fcc_ball(dx_of(nx), |x| pts.push(x));
    pts
}

/// Sites of the face-centred close-packed lattice of spacing dx laid from the corner of the
/// cube [−1, 1]³ (as Phantom's `set_unifdis` 'closepacked', not centred), kept where r ≤ 1,
/// in Phantom's order (x fastest, then y, then z), each handed to `site`.
fn fcc_ball(dx: f64, mut site: impl FnMut(V3)) {
    let dy = dx * 0.75f64.sqrt();
    let dz = dx * 6f64.sqrt() / 3.0;
    let (offx, offy) = (0.5 * dx, dy / 3.0);
    let count = |d: f64| ((1.0 - f64::EPSILON) * 2.0 / d) as usize + 1;
    let (nx, ny, nz) = (count(dx), count(dy), count(dz));
    for m in 1..=nz {
        for l in 1..=ny {
            let (mut x0, mut y0) = (-1.0 + 0.5 * offx, -1.0 + 0.5 * offy);
            // layer A (m mod 3 = 1) shifts even rows by dx/2; B (2) is dy/3 up with odd rows
            // shifted; C (0) is 2dy/3 up with even rows shifted
            let (row_even, layer) = (l % 2 == 0, m % 3);
            y0 += [2.0, 0.0, 1.0][layer] * offy;
            if row_even != (layer == 2) {
                x0 += offx;
            }
            let y = y0 + (l - 1) as f64 * dy;
            let z = -1.0 + 0.5 * dz + (m - 1) as f64 * dz;
            for k in 1..=nx {
                let x = x0 + (k - 1) as f64 * dx;
                if x * x + y * y + z * z <= 1.0 {
                    site(V3::new(x, y, z));
                }
            }
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phantom_ball_has_phantoms_counts() {
        // Phantom's set_sphere: 30 000 asked -> 32 799 (reference phantomsetup log: n_x = 30
        // gives 29 796, fewer than asked, so n_x = 31)
        assert_eq!(phantom_ball(30_000).len(), 32_799);
        assert_eq!(phantom_ball(29_796).len(), 29_796);
        assert_eq!(phantom_ball(6000).len(), 6875);
    }
}
