//! Tree gravity against direct summation: force and per-particle potential errors at θ = 0.5
//! for a uniform and a Plummer sphere of 10⁴ particles, errors falling with θ, momentum
//! conserved to round-off, and the potential energy of a uniform sphere against −3GM²/5R; and
//! the gravity a run computes (the tree plus the force pass's softened pairs and grad-h terms)
//! against direct summation of the same softened, grad-h-corrected pair forces.

use sph::gravity::{direct::direct, fmm::softened};
use sph::particles::{IGAS, Particles, V3};
use sph::rng::XorShift;
use sph::tree::Tree;

/// Particles of total mass 1 at radii from `radius(u)`, with h from the density `rho(r)`.
fn sphere(n: usize, radius: impl Fn(f64) -> f64, rho: impl Fn(f64) -> f64) -> Particles {
    let mut r = XorShift(0x9E3779B97F4A7C15);
    let mut p = Particles::default();
    p.massoftype[0] = 1.0 / n as f64;
    for _ in 0..n {
        let x = r.direction() * radius(r.next_f64());
        let h = 1.2 * (p.massoftype[0] / rho(x.norm())).cbrt();
        p.push(x, V3::zeros(), h, IGAS);
    }
    let (mut tree, order) = Tree::build(&p.pos);
    p.permute(&order);
    tree.refit(&p.pos, &p.h);
    p
}

fn uniform(n: usize) -> Particles {
    sphere(n, |u| u.cbrt(), |_| 3.0 / (4.0 * std::f64::consts::PI))
}

fn plummer(n: usize) -> Particles {
    // M(<r) = r³/(1+r²)^{3/2} (a = 1), truncated at 99.5% of the mass
    sphere(
        n,
        |u| {
            let u = 0.995 * u;
            let x = u.powf(2.0 / 3.0);
            (x / (1.0 - x)).sqrt()
        },
        |r| 3.0 / (4.0 * std::f64::consts::PI) * (1.0 + r * r).powf(-2.5),
    )
}

/// (rms relative force error, max error in Phantom's measure, |Σ m a| / Σ m |a|, total potential
/// energy ½ Σ m Φ); the per-particle potential against direct summation is asserted here.
fn errors(p: &Particles, theta: f64) -> (f64, f64, f64, f64) {
    let (tree, _) = Tree::build(&p.pos);
    let mut tree = tree;
    tree.refit(&p.pos, &p.h);
    let (mut acc, mut pot) = (Vec::new(), Vec::new());
    softened(p, &tree, theta, 1.0, &mut acc, &mut pot);
    let (ad, phid) = direct(p, 1.0);
    let dphi: Vec<f64> = (0..p.len())
        .map(|i| (pot[i] / phid[i] - 1.0).abs())
        .collect();
    let rms_phi = (dphi.iter().map(|e| e * e).sum::<f64>() / p.len() as f64).sqrt();
    let max_phi = dphi.iter().cloned().fold(0.0, f64::max);
    eprintln!("  theta {theta}: potential rms {rms_phi:.3e} max {max_phi:.3e}");
    // the potential converges faster than the force (it is one order smoother)
    assert!(
        rms_phi < 0.2 * theta.powi(4) && max_phi < theta.powi(4),
        "potential at theta {theta}: rms {rms_phi}, max {max_phi}"
    );
    let n = p.len();
    let mut s2 = 0.0;
    let mut mx: f64 = 0.0;
    let mut mxrel: f64 = 0.0;
    let mut mom = V3::zeros();
    let mut mabs = 0.0;
    let mut epot = 0.0;
    for i in 0..n {
        let abs = (acc[i] - ad[i]).norm();
        let e = abs / ad[i].norm();
        s2 += e * e;
        // Phantom's checkval measure: the absolute error (units G = M = R = 1), divided by |a|
        // only where it exceeds the tolerance — a particle near the centre of a sphere, where
        // |a| → 0, is judged by its absolute error
        let ph = if abs > MAX_TOL { e } else { abs };
        mx = mx.max(ph);
        mxrel = mxrel.max(e);
        mom += acc[i] * p.mass(i);
        mabs += p.mass(i) * acc[i].norm();
        epot += 0.5 * p.mass(i) * pot[i];
    }
    eprintln!("  theta {theta}: largest plain relative error {mxrel:.3e}");
    ((s2 / n as f64).sqrt(), mx, mom.norm() / mabs, epot)
}

/// Largest force error allowed (Phantom's checkval measure).
const MAX_TOL: f64 = 5e-3;

#[test]
fn tree_matches_direct_summation() {
    for (name, p) in [("uniform", uniform(10_000)), ("plummer", plummer(10_000))] {
        let (rms, mx, mom, _) = errors(&p, 0.5);
        eprintln!("{name}: theta 0.5 rms {rms:.3e} max {mx:.3e} momentum {mom:.3e}");
        assert!(rms <= 1e-3, "{name}: rms force error {rms}");
        assert!(mx <= MAX_TOL, "{name}: max force error {mx}");
        assert!(mom <= 1e-12, "{name}: momentum {mom}");
        let mut last = rms;
        for theta in [0.4, 0.3, 0.2] {
            let (r, _, _, _) = errors(&p, theta);
            eprintln!("{name}: theta {theta} rms {r:.3e}");
            assert!(
                r < last,
                "{name}: error does not fall at theta {theta}: {r} vs {last}"
            );
            last = r;
        }
    }
}

#[test]
fn uniform_sphere_potential_energy() {
    let p = uniform(10_000);
    let (_, _, _, epot) = errors(&p, 0.5);
    let exact = -0.6;
    eprintln!("uniform sphere: E_pot {epot:.5} vs {exact}");
    assert!((epot / exact - 1.0).abs() < 0.01, "E_pot = {epot}");
}

/// The gravity of a run: a cold (P = 0) uniform sphere of 8 000 particles at rest through
/// `Engine::derivs` — the density pass's h, Ω and ζ, the tree, and the force pass's softened
/// pair correction with the grad-h terms (Price & Monaghan 2007 eq. 35) — against direct
/// summation of a_a = −G Σ_b m_b {½[φ'(r, h_a) + φ'(r, h_b)] + ½[(ζ_a/Ω_a) F(r, h_a) +
/// (ζ_b/Ω_b) F(r, h_b)]} r̂ with the same h, Ω, ζ; and the potential per particle.
#[test]
fn a_runs_gravity_matches_direct_summation_with_grad_h_terms() {
    use sph::kernel::{Cubic, Kernel};
    let p = uniform(8_000);
    let mut st = sph::state::State::new(
        p,
        sph::boundary::Domain::open(),
        sph::units::Units::with_g_one(1.0, 1.0),
        sph::eos::Eos::Isothermal { cs2: 0.0 },
        1.2,
    );
    st.gravity = true;
    let prm = sph::params::Params {
        ieos: 1,
        ..Default::default()
    };
    let ph = sph::physics::Physics::decide(&st, &prm).unwrap();
    let mut eng = sph::step::Engine::default();
    eng.rebuild(&mut st);
    eng.derivs(&mut st, &prm, &ph).unwrap();
    let p = &st.parts;
    let (om, zeta) = (&st.derived.omega, eng.zeta());
    let (_, phid) = direct(p, 1.0);
    let n = p.len();
    let (mut e2, mut emax, mut p2) = (0.0, 0.0f64, 0.0);
    let mut zsum = 0.0;
    for a in 0..n {
        let mut want = V3::zeros();
        for b in 0..n {
            if b == a {
                continue;
            }
            let d = p.pos[a] - p.pos[b];
            let r = d.norm();
            let (ha, hb) = (p.h[a], p.h[b]);
            let grad =
                |h: f64| Cubic::CNORM * Cubic::df(r / h) / h.powi(4) * ((r / h) < 2.0) as u8 as f64;
            let f = 0.5
                * (sph::gravity::softening::force(r, ha) + sph::gravity::softening::force(r, hb))
                + 0.5 * (zeta[a] / om[a] * grad(ha) + zeta[b] / om[b] * grad(hb));
            want -= d * (p.mass(b) * f / r);
        }
        let got = st.derived.acc[a];
        let e = (got - want).norm() / want.norm();
        e2 += e * e;
        emax = emax.max(e);
        let ep = st.derived.phi[a] / phid[a] - 1.0;
        p2 += ep * ep;
        zsum += zeta[a].abs();
    }
    let (rms, rms_phi) = ((e2 / n as f64).sqrt(), (p2 / n as f64).sqrt());
    eprintln!(
        "run gravity vs direct with grad-h terms: rms {rms:.3e}, max {emax:.3e}; potential rms {rms_phi:.3e}"
    );
    assert!(zsum > 0.0, "no grad-h terms to test");
    assert!(rms < 1e-3 && emax < 1e-2, "force: rms {rms}, max {emax}");
    assert!(rms_phi < 1e-4, "potential: rms {rms_phi}");
}
