//! The star-formation scenes: what `sph setup` builds and reports, against Phantom's setup of the
//! same cloud and the analytic energy ratios.

mod common;
use sph::io::snapshot::read_state;
use sph::setup::cloud::erot;
use sph::state::State;

fn setup(scene: &str, over: &[(&str, &str)]) -> (State, Vec<String>, std::path::PathBuf) {
    let dir = common::scratch(&format!("scene-{scene}-{}", over.len()));
    let sc = sph::setup::find(scene).unwrap();
    let text = sph::setup::scene::with_overrides(sc.template, over);
    std::fs::write(dir.join("s.setup"), text).unwrap();
    let f = sph::setup::run_setup(scene, &dir.join("s")).unwrap();
    (read_state(&f.dump).unwrap(), f.report, dir)
}

fn gravitational_energy(st: &State) -> f64 {
    let (_, phi) = sph::gravity::direct::direct(&st.parts, st.units.g_code());
    (0..st.parts.len())
        .map(|i| 0.5 * st.parts.mass(i) * phi[i])
        .sum()
}

/// Phantom's phantomsetup printed for the same cloud: mean ρ 2.585e-19 g/cm³, t_ff 1.309e5 yr,
/// c_s 1.869e4 cm/s; 2×10⁵ particles are set up in seconds (Phantom: 273 s).
#[test]
fn r2sphere_matches_phantoms_setup_and_reports_the_checks() {
    let t0 = std::time::Instant::now();
    let (st, rep, dir) = setup("r2sphere", &[("n_particles", "200000")]);
    let secs = t0.elapsed().as_secs_f64();
    assert!(secs < 30.0, "setup of 2e5 particles took {secs:.1} s");
    let all = rep.join("\n");
    for want in [
        "total mass 2.0000 Msun",
        "mean density 2.5852e-19 g/cm^3",
        "free-fall time of the mean density 1.3094e5 yr",
        "isothermal sound speed 1.8687e4 cm/s",
        "Jeans mass",
        "alpha = E_therm/|E_grav|",
        "beta = E_rot/|E_grav|",
        "suggested tmax",
    ] {
        assert!(all.contains(want), "report lacks '{want}':\n{all}");
    }
    let setup_text = std::fs::read_to_string(dir.join("s.setup")).unwrap();
    assert!(setup_text.contains("#   free-fall time of the mean density"));
    // the .in of a star-formation run, as Phantom's
    let prm = sph::params::Params::read(&dir.join("s.in")).unwrap();
    assert_eq!(prm.icreate_sinks, 1);
    assert_eq!((prm.h_acc, prm.r_crit, prm.f_acc), (5.0, 10.0, 0.8));
    assert!(
        (prm.dtmax / 8226.99778 - 1.0).abs() < 1e-6,
        "dtmax {}",
        prm.dtmax
    );
    // centre of mass at the origin, particles inside R
    let n = st.parts.len();
    let com = st
        .parts
        .pos
        .iter()
        .fold(sph::particles::V3::zeros(), |a, x| a + x)
        / n as f64;
    assert!(com.norm() < 1e-9 * 10314.2, "com {com}");
    let r_max = st.parts.pos.iter().map(|x| x.norm()).fold(0.0, f64::max);
    assert!(r_max <= 10314.2 * (1.0 + 1e-3), "r_max {r_max}");
    // ρ ∝ r⁻²: half the mass inside R/2
    let inside = st
        .parts
        .pos
        .iter()
        .filter(|x| x.norm() < 0.5 * 10314.2)
        .count();
    assert!(
        ((inside as f64 / n as f64) - 0.5).abs() < 0.01,
        "{inside} of {n}"
    );
}

/// Solid-body rotation of the ρ ∝ r⁻² cloud: β = (1/9) M R² ω² / (G M²/R) (I = 2MR²/9,
/// E_grav = −GM²/R); α = (3/2) M c_s² / (G M²/R).
#[test]
fn r2sphere_energy_ratios_are_the_analytic_ones() {
    let (st, rep, _) = setup(
        "r2sphere",
        &[("n_particles", "5000"), ("angvel", "1.35e-13")],
    );
    let g = st.units.g_code();
    let (m, r) = (2.0, 10314.2);
    let omega = 1.35e-13 * st.units.utime;
    let beta = (m * r * r * omega * omega / 9.0) / (g * m * m / r);
    let alpha = 1.5 * m * st.eos.polyk() / (g * m * m / r);
    let eg = gravitational_energy(&st);
    let b = erot(&st.parts) / eg.abs();
    let a = 1.5 * m * st.eos.polyk() / eg.abs();
    eprintln!("alpha {a:.4} (analytic {alpha:.4}), beta {b:.4e} (analytic {beta:.4e}); {rep:?}");
    assert!((b / beta - 1.0).abs() < 0.03, "beta {b} vs {beta}");
    assert!((a / alpha - 1.0).abs() < 0.03, "alpha {a} vs {alpha}");
}

/// Boss & Bodenheimer's cloud: α = 0.26, β = 0.16, and the m = 2 perturbation is there.
#[test]
fn boss_bodenheimer_has_its_energy_ratios_and_perturbation() {
    let (st, _, _) = setup("boss-bodenheimer", &[("n_particles", "5000")]);
    let eg = gravitational_energy(&st);
    let m: f64 = (0..st.parts.len()).map(|i| st.parts.mass(i)).sum();
    let a = 1.5 * m * st.eos.polyk() / eg.abs();
    let b = erot(&st.parts) / eg.abs();
    assert!((a - 0.26).abs() < 0.015, "alpha {a}");
    assert!((b - 0.16).abs() < 0.01, "beta {b}");
    // mass in |cos 2φ| > 0.5 wedges: (1 + A·(3√3/2π)) / 2 more on the bar's axis than across it
    let (mut on, mut off) = (0usize, 0usize);
    for x in &st.parts.pos {
        let c = (2.0 * x[1].atan2(x[0])).cos();
        if c > 0.5 {
            on += 1;
        } else if c < -0.5 {
            off += 1;
        }
    }
    let ratio = on as f64 / off as f64;
    let k = 3.0 * 3f64.sqrt() / (2.0 * std::f64::consts::PI);
    let expect = (1.0 + 0.1 * k) / (1.0 - 0.1 * k);
    assert!(
        (ratio / expect - 1.0).abs() < 0.02,
        "ratio {ratio} vs {expect}"
    );
}

/// The turbulent cloud: E_kin/|E_grav| as asked (E_grav = −3GM²/5R), no bulk motion, the same
/// seed gives the same field and another seed another.
#[test]
fn cluster_turbulence_is_scaled_and_reproducible() {
    let (st, _, _) = setup(
        "cluster",
        &[("n_particles", "3000"), ("virial_ratio", "0.5")],
    );
    let p = &st.parts;
    let m: f64 = (0..p.len()).map(|i| p.mass(i)).sum();
    let ek: f64 = (0..p.len())
        .map(|i| 0.5 * p.mass(i) * p.vel[i].norm_squared())
        .sum();
    let r = 0.1875 * sph::units::PC / sph::units::AU;
    let eg = 0.6 * st.units.g_code() * m * m / r;
    assert!((ek / eg - 0.5).abs() < 1e-10, "virial ratio {}", ek / eg);
    let mom = (0..p.len()).fold(sph::particles::V3::zeros(), |a, i| a + p.vel[i] * p.mass(i));
    assert!(mom.norm() < 1e-10 * (2.0 * ek * m).sqrt());
    let (again, _, _) = setup(
        "cluster",
        &[
            ("n_particles", "3000"),
            ("virial_ratio", "0.5"),
            ("seed", "42"),
        ],
    );
    assert_eq!(again.parts.vel, st.parts.vel);
    let (other, _, _) = setup(
        "cluster",
        &[
            ("n_particles", "3000"),
            ("virial_ratio", "0.5"),
            ("seed", "7"),
        ],
    );
    assert_ne!(other.parts.vel, st.parts.vel);
}

/// `sph analyse energies` on a uniform sphere in solid-body rotation (the Boss–Bodenheimer cloud
/// without its perturbation): α = (3/2) M c_s² / (3GM²/5R), β = (MR²ω²/5) / (3GM²/5R); E_grav
/// from the tree (the setup's dump holds no potential).
#[test]
fn analyse_energies_of_a_rotating_uniform_sphere() {
    let (st, _, _) = setup(
        "boss-bodenheimer",
        &[
            ("n_particles", "8000"),
            ("amplitude", "0.0"),
            ("eos", "\"isothermal\""),
        ],
    );
    let e = sph::analysis::energies::energies(&st);
    let g = st.units.g_code();
    let (m, r) = (1.0, 5e16 / sph::units::AU);
    let omega = 7.2e-13 * st.units.utime;
    let eg = 0.6 * g * m * m / r;
    let alpha = 1.5 * m * st.eos.polyk() / eg;
    let beta = m * r * r * omega * omega / 5.0 / eg;
    eprintln!(
        "alpha {:.4} (analytic {alpha:.4}), beta {:.4} (analytic {beta:.4}), E_grav {:.4e} vs {:.4e}",
        e.alpha(),
        e.beta(),
        e.egrav,
        -eg
    );
    assert!(
        (e.alpha() / alpha - 1.0).abs() < 0.02,
        "alpha {}",
        e.alpha()
    );
    assert!((e.beta() / beta - 1.0).abs() < 0.02, "beta {}", e.beta());
    assert!(
        (e.virial() / e.beta() - 1.0).abs() < 1e-3,
        "pure rotation: E_kin = E_rot ({} vs {})",
        e.virial(),
        e.beta()
    );
}

/// The cluster's turbulence measured, not restated: the field the scene builds (its
/// setups/cluster.toml defaults, P(k) ∝ k⁻⁴ up to k = 12 in units of 2π/L), sampled on a 32³
/// grid of its periodic box and Fourier transformed: the power per mode falls as |k|^−4 (the
/// least-squares slope of ln|v̂|² against ln|k| over the modes), there is none beyond
/// k = 12, and every mode is transverse (k·v̂ = 0: ∇·v = 0).
#[test]
fn cluster_turbulence_spectrum_is_k_minus_4_to_k_12_and_divergence_free() {
    use sph::particles::V3;
    let (l, kmax, power) = (2.0, 12i64, -4.0);
    let n = 32usize;
    let pts: Vec<V3> = (0..n * n * n)
        .map(|c| {
            let (i, j, k) = (c / (n * n), (c / n) % n, c % n);
            V3::new(i as f64, j as f64, k as f64) * (l / n as f64)
        })
        .collect();
    let v = sph::setup::turbulence::velocity_field(&pts, l, kmax, power, 3);
    // the discrete transform, one axis at a time: v̂(k) = (1/N³) Σ_x v(x) e^{−2πi k·x/L}
    let kr = kmax + 2; // two shells beyond k_max, which must be empty
    let nk = (2 * kr + 1) as usize;
    let tw = |k: i64, i: usize| {
        let a = -std::f64::consts::TAU * (k * i as i64) as f64 / n as f64;
        (a.cos(), a.sin())
    };
    type C3 = [(f64, f64); 3];
    let mul = |a: &C3, (c, s): (f64, f64)| -> C3 {
        std::array::from_fn(|d| (a[d].0 * c - a[d].1 * s, a[d].0 * s + a[d].1 * c))
    };
    let add = |a: &mut C3, b: &C3| {
        for d in 0..3 {
            a[d].0 += b[d].0;
            a[d].1 += b[d].1;
        }
    };
    // along z (k_z ≥ 0 only: the field is real)
    let mut fz = vec![[(0.0, 0.0); 3]; n * n * (kr as usize + 1)];
    for i in 0..n * n {
        for kz in 0..=kr {
            let mut s: C3 = [(0.0, 0.0); 3];
            for z in 0..n {
                let x = v[i * n + z];
                let t = mul(&[(x[0], 0.0), (x[1], 0.0), (x[2], 0.0)], tw(kz, z));
                add(&mut s, &t);
            }
            fz[i * (kr as usize + 1) + kz as usize] = s;
        }
    }
    let nz = kr as usize + 1;
    let mut fy = vec![[(0.0, 0.0); 3]; n * nk * nz];
    for x in 0..n {
        for ky in -kr..=kr {
            for kz in 0..nz {
                let mut s: C3 = [(0.0, 0.0); 3];
                for y in 0..n {
                    add(&mut s, &mul(&fz[(x * n + y) * nz + kz], tw(ky, y)));
                }
                fy[(x * nk + (ky + kr) as usize) * nz + kz] = s;
            }
        }
    }
    let norm = 1.0 / (n * n * n) as f64;
    let (mut sxx, mut sxy, mut sx, mut sy, mut cnt) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut p_in, mut p_out, mut worst_div) = (0.0f64, 0.0f64, 0.0f64);
    for kx in -kr..=kr {
        for ky in -kr..=kr {
            for kz in 0..=kr {
                if kz == 0 && (ky < 0 || (ky == 0 && kx <= 0)) {
                    continue;
                }
                let mut s: C3 = [(0.0, 0.0); 3];
                for x in 0..n {
                    add(
                        &mut s,
                        &mul(
                            &fy[(x * nk + (ky + kr) as usize) * nz + kz as usize],
                            tw(kx, x),
                        ),
                    );
                }
                let p2: f64 = s
                    .iter()
                    .map(|c| (c.0 * c.0 + c.1 * c.1) * norm * norm)
                    .sum();
                let kn = ((kx * kx + ky * ky + kz * kz) as f64).sqrt();
                if kn > kmax as f64 + 1e-9 {
                    p_out = p_out.max(p2);
                    continue;
                }
                p_in = p_in.max(p2);
                // k·v̂ relative to |k||v̂|
                let kd = [kx as f64, ky as f64, kz as f64];
                let dot = (
                    (0..3).map(|d| kd[d] * s[d].0).sum::<f64>(),
                    (0..3).map(|d| kd[d] * s[d].1).sum::<f64>(),
                );
                let dn = (dot.0 * dot.0 + dot.1 * dot.1).sqrt() * norm / (kn * p2.sqrt());
                worst_div = worst_div.max(dn);
                let (x, y) = (kn.ln(), p2.ln());
                (sxx, sxy, sx, sy, cnt) = (sxx + x * x, sxy + x * y, sx + x, sy + y, cnt + 1.0);
            }
        }
    }
    let slope = (cnt * sxy - sx * sy) / (cnt * sxx - sx * sx);
    eprintln!(
        "turbulence: {cnt} modes to k = {kmax}, slope of ln P against ln k {slope:.4}, largest |k.v|/(|k||v|) {worst_div:.2e}, power beyond k_max {:.2e} of the largest",
        p_out / p_in
    );
    assert!((slope - power).abs() < 0.1, "spectral slope {slope}");
    assert!(
        p_out < 1e-24 * p_in,
        "power beyond k_max: {p_out} against {p_in}"
    );
    assert!(worst_div < 1e-10, "a mode is not transverse: {worst_div}");
}
