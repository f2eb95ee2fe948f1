//! Tree neighbour candidates contain every true neighbour (brute force) on uniform, strongly
//! clustered and periodic-wrapped sets; and the h–ρ solve on a lattice.

mod common;
use sph::boundary::Domain;
use sph::hydro::density::{DensityIn, DensityOut, density};
use sph::particles::{IGAS, Particles, V3};
use sph::rng::XorShift;
use sph::tree::{Tree, candidates};

/// Reorder `p` along a new tree and solve h–ρ (cubic kernel, h_fact 1.2) at tolerance `tolh`,
/// with the velocity gradient when `gradv`.
fn solve_density(p: &mut Particles, dom: &Domain, tolh: f64, gradv: bool) -> DensityOut {
    let (mut tree, order) = Tree::build(&p.pos);
    p.permute(&order);
    tree.refit(&p.pos, &p.h);
    let mut out = DensityOut::default();
    let din = DensityIn {
        gradv,
        ..DensityIn::plain(1.2, tolh)
    };
    density(p, &tree, dom, &din, &mut out).unwrap();
    out
}

fn check(pos: Vec<V3>, dom: Domain, radius: f64) {
    let (tree, order) = Tree::build(&pos);
    let pos: Vec<V3> = order.iter().map(|&k| pos[k as usize]).collect();
    let h = vec![radius / 2.0; pos.len()];
    let mut tree = tree;
    tree.refit(&pos, &h);
    let (mut stack, mut out) = (Vec::new(), Vec::new());
    let mut total = 0;
    for i in (0..pos.len()).step_by(7) {
        let c = [pos[i][0], pos[i][1], pos[i][2]];
        candidates(
            &tree, &dom, &c, &[0.0; 3], radius, 0.0, &mut stack, &mut out,
        );
        let got: std::collections::HashSet<u32> = out.iter().copied().collect();
        for j in 0..pos.len() {
            if dom.sep(&pos[i], &pos[j]).norm() < radius {
                assert!(got.contains(&(j as u32)), "neighbour {j} of {i} missed");
                total += 1;
            }
        }
    }
    assert!(total > 0);
}

#[test]
fn uniform_clustered_and_periodic_sets() {
    let mut r = XorShift(88172645463325252);
    let uni: Vec<V3> = (0..20000)
        .map(|_| V3::new(r.next_f64(), r.next_f64(), r.next_f64()))
        .collect();
    check(uni.clone(), Domain::open(), 0.06);
    // power-law cluster: radius ∝ u^3, so density rises steeply toward the centre
    let clus: Vec<V3> = (0..20000)
        .map(|_| {
            let rad = r.next_f64().powi(3);
            let (ct, ph) = (
                2.0 * r.next_f64() - 1.0,
                std::f64::consts::TAU * r.next_f64(),
            );
            let st = (1.0 - ct * ct).sqrt();
            V3::new(rad * st * ph.cos(), rad * st * ph.sin(), rad * ct)
        })
        .collect();
    check(clus.clone(), Domain::open(), 0.01);
    check(clus, Domain::open(), 0.2);
    let dom = Domain {
        min: V3::zeros(),
        max: V3::new(1.0, 1.0, 1.0),
        periodic: [true; 3],
    };
    check(uni.clone(), dom.clone(), 0.08);
    let dom2 = Domain {
        min: V3::zeros(),
        max: V3::new(1.0, 1.0, 1.0),
        periodic: [false, true, true],
    };
    check(uni, dom2, 0.08);
}

#[test]
fn h_rho_converges_on_a_lattice() {
    // cubic lattice, periodic: ρ = 1 exactly; the cubic spline at h_fact = 1.2 gives it to 1e-3
    let n = 16;
    let dx = 1.0 / n as f64;
    let mut p = Particles::default();
    p.massoftype[0] = dx * dx * dx;
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let x = V3::new(
                    (i as f64 + 0.5) * dx,
                    (j as f64 + 0.5) * dx,
                    (k as f64 + 0.5) * dx,
                );
                // start far from the answer so the iteration has work to do
                p.push(
                    x,
                    V3::zeros(),
                    2.0 * dx * (1.0 + 0.3 * ((i + j + k) % 3) as f64),
                    IGAS,
                );
            }
        }
    }
    let dom = Domain {
        min: V3::zeros(),
        max: V3::new(1.0, 1.0, 1.0),
        periodic: [true; 3],
    };
    let out = solve_density(&mut p, &dom, 1e-4, false);
    for i in 0..p.len() {
        assert!((out.rho[i] - 1.0).abs() < 1e-3, "rho = {}", out.rho[i]);
        assert!((out.h[i] - 1.2 * dx).abs() / (1.2 * dx) < 1e-3);
        assert!(out.divv[i].abs() < 1e-12);
        assert!(
            out.nneigh[i] > 40 && out.nneigh[i] < 80,
            "{}",
            out.nneigh[i]
        );
    }
}

/// The velocity gradient the viscosity's reconstruction uses is exact for a linear field, on
/// a disordered set too (the kernel moment τ is inverted, Price 2012 eq. 81): v = A x with a
/// non-symmetric A gives sym(A) at every particle whose kernel lies inside the set.
#[test]
fn velocity_gradient_exact_for_a_linear_field() {
    let mut r = XorShift(2463534242);
    let mut p = Particles::default();
    p.massoftype[0] = 1.0 / 8000.0;
    let a = [[0.3, -1.1, 0.4], [0.7, -0.2, 1.3], [-0.5, 0.9, 0.6]];
    while p.len() < 8000 {
        let x = V3::new(r.next_f64(), r.next_f64(), r.next_f64());
        let v = V3::from_fn(|i, _| (0..3).map(|j| a[i][j] * x[j]).sum());
        p.push(x, v, 0.06, IGAS);
    }
    let out = solve_density(&mut p, &Domain::open(), 1e-6, true);
    let want = [
        a[0][0],
        a[1][1],
        a[2][2],
        0.5 * (a[0][1] + a[1][0]),
        0.5 * (a[0][2] + a[2][0]),
        0.5 * (a[1][2] + a[2][1]),
    ];
    let mut checked = 0;
    for i in 0..p.len() {
        let x = p.pos[i];
        let reach = 2.0 * out.h[i];
        if (0..3).all(|k| x[k] > reach && x[k] < 1.0 - reach) {
            for k in 0..6 {
                assert!(
                    (out.gradv[i][k] - want[k]).abs() < 1e-9,
                    "particle {i}: gradv {:?} against {want:?}",
                    out.gradv[i]
                );
            }
            checked += 1;
        }
    }
    assert!(checked > 1000, "{checked} interior particles");
}
