//! Print total energy after each step of a run (diagnostic): `energy_trace IN NSTEPS`.
use sph::params::Params;
use sph::step::Engine;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let inp = std::path::Path::new(&a[1]);
    let n: usize = a[2].parse().unwrap();
    let prm = Params::read(inp).unwrap();
    let mut eng = Engine::default();
    let dump = inp.parent().unwrap().join(&prm.dumpfile);
    let (mut st, ph) = sph::simulation::start(&dump, &prm, &mut eng).unwrap();
    let e0 = sph::energies::totals(&st).etot;
    for k in 0..n {
        let (dt, i, why) = eng.timestep(&st, &prm);
        let v0 = st.parts.vel.clone();
        let a0 = st.derived.acc.clone();
        let io0 = st.parts.iorig.clone();
        eng.step(&mut st, &prm, &ph, dt).unwrap();
        // estimated energy error of the step: ¼ dt Σ m |Δv·Δa|
        let mut idx = vec![0usize; io0.len()];
        for (k, &o) in io0.iter().enumerate() {
            idx[(o - 1) as usize] = k;
        }
        let mut est = 0.0;
        for i in 0..st.parts.len() {
            let k = idx[(st.parts.iorig[i] - 1) as usize];
            est += st.parts.mass(i) * (st.parts.vel[i] - v0[k]).dot(&(st.derived.acc[i] - a0[k]));
        }
        print!("est {:.3e} ", 0.25 * dt * est / e0);
        let t = sph::energies::totals(&st);
        let mut st2 = st.clone();
        let mut e2 = Engine::default();
        e2.rebuild(&mut st2);
        e2.initial_derivs(&mut st2, &prm, &ph).unwrap();
        let pp = &st2.parts;
        let d = &st2.derived;
        let mut sva = 0.0;
        let mut sabs = 0.0;
        for i in 0..pp.len() {
            let m = pp.mass(i);
            let x = m * pp.vel[i].dot(&d.acc[i]) + m * d.dudt[i];
            sva += x;
            sabs += m * pp.vel[i].dot(&d.acc[i]).abs() + m * d.dudt[i].abs();
        }
        print!("dE/dt(semi-discrete)/scale = {:.3e} ", sva / sabs);
        println!(
            "{k} t={:.4e} dt={dt:.3e} ({why} {i}) dE/E={:.3e} ekin={:.4e} eth={:.4e} amax={:.2}",
            st.time,
            t.etot / e0 - 1.0,
            t.ekin,
            t.etherm,
            st.parts.alpha.iter().cloned().fold(0.0, f64::max)
        );
    }
}
