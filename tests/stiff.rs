//! Issue 7's stiff and extreme scenes: each against its exact answer, with no negative or
//! non-finite value anywhere (the engine's guards would stop the run) and its figures printed
//! for the README's table.

mod common;
use sph::energies::totals;
use sph::exact::sedov;
use sph::io::snapshot::read_state;
use sph::simulation::run;

/// Sedov–Taylor with the ambient gas at 10⁻⁶ of the blast's specific energy (not zero), to the
/// time the shock has crossed a third of the box.
#[test]
fn strong_sedov_contrast_1e6_to_a_third_of_the_box() {
    let nx = "24";
    // the blast's peak u from a setup with cold gas, then the ambient u at 10⁻⁶ of it
    let dir = common::scratch("strong-sedov-probe");
    common::setup_scene(&dir, "sedov", "p", &[("nx", nx)]);
    let st = read_state(&dir.join("p_00000.tmp")).unwrap();
    let umax = st.parts.u.iter().cloned().fold(0.0, f64::max);
    let u0 = 1e-6 * umax;
    // R = 1/3 at t = (R/ξ)^(5/2) (ρ/E)^(1/2)
    let xi = sedov::radius(1.0, 1.0, 1.0, 5.0 / 3.0);
    let t = (1.0 / 3.0 / xi).powf(2.5);
    let dir = common::scratch("strong-sedov");
    let inp = common::setup_scene(
        &dir,
        "sedov",
        "s",
        &[
            ("nx", nx),
            ("u_ambient", &format!("{u0:e}")),
            ("tmax", &format!("{t:.6}")),
            ("dtmax", &format!("{:.6}", t / 3.0)),
        ],
    );
    let s = run(&inp, &common::quiet()).unwrap();
    let first = read_state(&s.dumps[0]).unwrap();
    let contrast = first.parts.u.iter().cloned().fold(0.0, f64::max) / u0;
    assert!(contrast >= 1e6, "energy contrast {contrast}");
    let mut umin = f64::INFINITY;
    for d in &s.dumps {
        let st = read_state(d).unwrap();
        umin = umin.min(st.parts.u.iter().cloned().fold(f64::INFINITY, f64::min));
        assert!((0..st.parts.len()).all(|i| st.rho_from_h(i) > 0.0));
    }
    let last = read_state(s.dumps.last().unwrap()).unwrap();
    let (e0, e1) = (totals(&first).etot, totals(&last).etot);
    let de = (e1 - e0) / e0;
    let rs = common::shock_radius(&last);
    let rst = sedov::radius(1.0, 1.0, last.time, 5.0 / 3.0);
    eprintln!(
        "strong Sedov nx={nx}: contrast {contrast:.2e}, t = {:.4}, R = {rs:.4} vs {rst:.4} ({:+.2}%), dE/E = {de:.2e}, min u = {umin:.3e} (u0 {u0:.3e}), {} steps {:.1} s",
        last.time,
        100.0 * (rs / rst - 1.0),
        s.steps,
        s.wall
    );
    assert!((rs / rst - 1.0).abs() < 0.05, "shock radius {rs} vs {rst}");
    assert!(de.abs() < 1e-3, "energy error {de}");
    assert!(umin > 0.0, "u fell to {umin}");
}

/// The r²-sphere collapse with sinks off, barotropic, with the last threshold lowered to
/// 10⁻⁸ g cm⁻³ so that one run crosses all three stiffenings (γ = 1.4 above 10⁻¹³, 1.1 above
/// 10⁻¹⁰, 5/3 above 10⁻⁸), to ρ_max ≥ 10⁻⁷ g cm⁻³ = 10³ × the sink creation density: the
/// h–ρ solve and the timestep follow without a crash, and dt falls as the density rises.
#[test]
fn collapse_far_past_rho_crit_with_sinks_off() {
    let dir = common::scratch("deep-collapse");
    let inp = common::setup_scene(
        &dir,
        "r2sphere",
        "c",
        &[
            ("n_particles", "3000"),
            ("eos", "\"barotropic\""),
            ("tmax_tff", "0.2"),
        ],
    );
    let text = std::fs::read_to_string(&inp).unwrap();
    let mut prm = sph::params::Params::parse(&text, &inp).unwrap();
    prm.icreate_sinks = 0;
    prm.rhocrit3 = 1e-8;
    prm.rhofinal_cgs = 1e-7;
    let layout = sph::params::InLayout {
        gravity: true,
        sinks_section: true,
    };
    std::fs::write(&inp, prm.to_in_string(layout, "test")).unwrap();
    let s = run(&inp, &common::quiet()).unwrap();
    let last = read_state(s.dumps.last().unwrap()).unwrap();
    assert!(last.sinks.is_empty());
    let ud = last.units.unit_density();
    // (ρ_max [g/cm³], dt, T_max) along the run, from the .ev columns of those labels
    let ev = sph::io::ev::read(&dir.join("c01.ev")).unwrap();
    let col = |label: &str| {
        ev.column(label)
            .unwrap_or_else(|| panic!("no '{label}' column in {:?}", ev.labels))
    };
    let (rho_max, dt, t_max) = (col("rho max"), col("dt"), col("temp max"));
    let rows: Vec<(f64, f64, f64)> = (0..rho_max.len())
        .map(|k| (rho_max[k] * ud, dt[k], t_max[k]))
        .filter(|r| r.1 > 0.0)
        .collect();
    let (rho_end, _, t_end) = *rows.last().unwrap();
    assert!(rho_end >= 1e-7, "rho_max reached only {rho_end:e}");
    // the barotropic temperature at the end: 10 K × (10⁻¹⁰/10⁻¹³)^0.4 × (10⁻⁸/10⁻¹⁰)^0.1 ×
    // (ρ/10⁻⁸)^(2/3) at least (the densest particle sits above all three thresholds)
    let t_expected = 10.0 * 1e3f64.powf(0.4) * 1e2f64.powf(0.1) * (rho_end / 1e-8).powf(2.0 / 3.0);
    assert!(
        (t_end / t_expected - 1.0).abs() < 0.1,
        "T_max {t_end} vs barotropic {t_expected}"
    );
    // dt at the first row past each decade of ρ_max
    eprintln!(
        "deep collapse, {} steps {:.1} s: rho_max [g/cm3] -> dt [code]",
        s.steps, s.wall
    );
    let mut dts = Vec::new();
    for d in -18..=-7 {
        let lim = 10f64.powi(d);
        if let Some(r) = rows
            .iter()
            .find(|r| r.0 >= lim)
            .filter(|r| r.0 < 10.0 * lim)
        {
            eprintln!("  {:.2e}  {:.3e}  T_max {:.0} K", r.0, r.1, r.2);
            dts.push(r.1);
        }
    }
    // the step falls with the density: by more than 10³ from the start to 10⁻⁷ g/cm³
    assert!(dts.len() >= 4);
    assert!(
        dts[0] / dts.last().unwrap() > 1e3,
        "dt fell only from {} to {}",
        dts[0],
        dts.last().unwrap()
    );
}

/// One Noh run with the given viscosity form ("reconstructed" or "phantom"), measured by
/// exact::noh::errors.
fn noh(n: &str, form: &str) -> sph::exact::noh::Errors {
    let dir = common::scratch(&format!("noh{n}{form}"));
    let viscosity = format!("\"{form}\"");
    let inp = common::setup_scene(
        &dir,
        "noh",
        "n",
        &[("n_particles", n), ("viscosity", &viscosity)],
    );
    let s = run(&inp, &common::quiet()).unwrap();
    let st = read_state(s.dumps.last().unwrap()).unwrap();
    assert!(st.parts.u.iter().all(|u| u.is_finite() && *u > 0.0));
    // energy conserved to the integrator's error, momentum to round-off, with either form
    let (t0, t1) = (totals(&read_state(&s.dumps[0]).unwrap()), totals(&st));
    let de = (t1.etot - t0.etot) / t0.etot;
    assert!(de.abs() < 1e-3, "Noh ({form}): energy changed by {de:e}");
    let p = &st.parts;
    let sum_mv: f64 = (0..p.len()).map(|i| p.mass(i) * p.vel[i].norm()).sum();
    let dp: f64 = (0..3)
        .map(|k| (t1.mom[k] - t0.mom[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        dp < 1e-12 * sum_mv,
        "Noh ({form}): momentum changed by {dp:e}"
    );
    let e = sph::exact::noh::errors(&st);
    eprintln!(
        "Noh N = {} ({form} viscosity), dE/E = {de:.2e}: t = {}, shock at {:+.1}% of t/3, post-shock rho {:+.1}% of 64, centre rho = {:.1}, u = {:.3} vs 0.5 (wall heating), pre-shock u {:.2e}, {} steps {:.1} s",
        st.parts.len(),
        st.time,
        100.0 * (e.shock - 1.0),
        100.0 * (e.plateau - 1.0),
        e.rho_centre,
        e.u_centre,
        e.u_preshock,
        s.steps,
        s.wall
    );
    e
}

/// Noh's implosion (3D, γ = 5/3, Mach ~10³ infall) against the exact solution: shock at t/3,
/// 64 ρ₀ behind it. With the scene's default viscosity (reconstructed to pair midpoints) the
/// smooth converging inflow stays cold, so at 3×10⁴ particles the shock is within 13% of t/3
/// and the plateau within 27% of 64 (measured +9.7% and −21%), both errors falling from 8 000
/// particles; Phantom's form heats the inflow a hundredfold more and is far worse at the
/// same N (README's table).
#[test]
fn noh_implosion_shock_and_post_shock_density() {
    let r8 = noh("8000", "reconstructed");
    let r30 = noh("30000", "reconstructed");
    let p8 = noh("8000", "phantom");
    assert!(
        (r30.shock - 1.0).abs() < 0.13,
        "shock at {} of t/3 (N = 3e4)",
        r30.shock
    );
    assert!(
        (1.0 - r30.plateau).abs() < 0.27,
        "post-shock density {} of 64 (N = 3e4)",
        r30.plateau
    );
    // both errors fall with resolution
    assert!(
        (r30.shock - 1.0).abs() < 0.9 * (r8.shock - 1.0).abs(),
        "shock position does not converge: {} -> {} of t/3",
        r8.shock,
        r30.shock
    );
    assert!(
        (1.0 - r30.plateau) < 0.9 * (1.0 - r8.plateau),
        "post-shock density does not converge: {} -> {} of 64",
        r8.plateau,
        r30.plateau
    );
    // the inflow ahead of the shock stays cold (adiabatic: ≈ 5e-6); Phantom's form heats it
    assert!(
        r30.u_preshock < 1e-3,
        "pre-shock u = {} (viscous heating of the smooth inflow)",
        r30.u_preshock
    );
    assert!(
        p8.u_preshock > 10.0 * r8.u_preshock,
        "Phantom's viscosity form: pre-shock u {} against {} reconstructed",
        p8.u_preshock,
        r8.u_preshock
    );
    assert!(
        (p8.shock - 1.0).abs() > (r8.shock - 1.0).abs() && p8.plateau < r8.plateau,
        "Phantom's form is expected further from the exact solution at N = 8000"
    );
    // wall heating remains at the centre
    assert!(
        r30.u_centre.is_finite() && r30.u_centre > 0.5,
        "wall heating expected at the centre"
    );
}

/// What one colliding-flows run gives: (median density of the inner half of the stopped layer,
/// jump ρ₂/ρ₁,
/// overlap of the two streams in units of the layer's h).
/// (median layer density, jump ratio, stream overlap in h, layer mass / mass swept by the
/// shocks 2 ρ₀ (v + v_s) t A).
fn colliding(name: &str, mach: f64, nx: &str, ny: &str, tmax: &str) -> (f64, f64, f64, f64) {
    let dir = common::scratch(name);
    let inp = common::setup_scene(
        &dir,
        "colliding-flows",
        "c",
        &[
            ("mach", &format!("{mach:.1}")),
            ("nx", nx),
            ("ny", ny),
            ("tmax", tmax),
            ("dtmax", tmax),
        ],
    );
    let s = run(&inp, &common::quiet()).unwrap();
    let st = read_state(s.dumps.last().unwrap()).unwrap();
    let p = &st.parts;
    let n = p.len();
    // linear momentum conserved to round-off
    let (m0, m1) = (
        totals(&read_state(&s.dumps[0]).unwrap()).mom,
        totals(&st).mom,
    );
    let sum_mv: f64 = (0..n).map(|i| p.mass(i) * mach).sum();
    let dp = ((m1[0] - m0[0]).powi(2) + (m1[1] - m0[1]).powi(2) + (m1[2] - m0[2]).powi(2)).sqrt();
    assert!(dp < 1e-10 * sum_mv, "momentum changed by {dp}");
    let l = sph::setup::colliding_flows::layer(&st, mach);
    let d = &st.domain;
    let area = (d.max[1] - d.min[1]) * (d.max[2] - d.min[2]);
    let swept = 2.0 * (mach + l.vs) * st.time * area;
    let mass_ratio = l.count as f64 * p.mass(0) / swept;
    eprintln!(
        "layer mass {:.4e} against swept {swept:.4e} ({mass_ratio:.3})",
        l.count as f64 * p.mass(0)
    );
    eprintln!(
        "colliding flows Mach {mach}, N = {n}, t = {:.2e}: {} particles in the layer, median rho = {:.3e} vs jump {:.4e} ({:+.0}%); streams overlap by {:.2} h_layer; shocks at +-{:.2e}; {} steps {:.1} s",
        st.time,
        l.count,
        l.median_rho,
        l.ratio,
        100.0 * (l.median_rho / l.ratio - 1.0),
        l.overlap_h,
        l.vs * st.time,
        s.steps,
        s.wall
    );
    (l.median_rho, l.ratio, l.overlap_h, mass_ratio)
}

/// Isothermal streams colliding at Mach 5, where the layer (1/M² of the swept length thick)
/// is resolved: its density against the jump condition ρ₂/ρ₁ = ((v + v_s)/c_s)², and the two
/// streams kept apart.
#[test]
fn colliding_flows_mach_5_jump_condition() {
    let (rho, ratio, overlap, mass) = colliding("colliding5", 5.0, "64", "16", "0.075");
    assert!(
        (0.85..1.05).contains(&mass),
        "layer mass / swept mass = {mass}"
    );
    assert!(
        (rho / ratio - 1.0).abs() < 0.2,
        "layer density {rho} vs {ratio}"
    );
    assert!(overlap < 3.0, "streams interpenetrate by {overlap} h");
}

/// At Mach 100 the layer should be 10⁴ times denser than the streams and 10⁻⁴ of the swept
/// length thick: at any resolution a test can afford it is thinner than one smoothing length,
/// so its SPH density stays far below M² (reported; issue 7). What must hold: the run goes
/// through the 200 c_s velocity jump without a crash, momentum stays zero, the streams do not
/// pass through each other, and the layer holds the mass the shocks swept, compressed.
#[test]
fn colliding_flows_mach_100_stay_apart() {
    let (rho, ratio, overlap, mass) = colliding("colliding100", 100.0, "32", "8", "0.0025");
    eprintln!("Mach 100: layer rho {rho:.3e} against the jump {ratio:.3e}");
    // the layer holds the gas the shocks swept (less the few planes still being stopped at
    // its faces: 0.75 at this resolution), and no more; it is compressed far above the
    // streams (to the line density of the lattice's columns, ~50 here: see README)
    assert!(
        (0.6..1.05).contains(&mass),
        "layer mass / swept mass = {mass}"
    );
    assert!(rho > 10.0, "layer density {rho}");
    assert!(overlap < 3.0, "streams interpenetrate by {overlap} h");
}

/// The reconstructed viscosity (the `noh` scene's default) sums in a fixed order too: the
/// dumps and `.ev` of a short Noh run are identical on 1 and 2 threads.
#[test]
fn noh_reconstructed_viscosity_identical_on_one_and_two_threads() {
    let over = [("n_particles", "3000"), ("tmax", "0.2"), ("dtmax", "0.2")];
    common::assert_thread_independent("noh", "t", &over);
}
