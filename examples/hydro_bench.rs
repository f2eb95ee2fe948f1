//! Wall time of the density (h–ρ) pass and the force pass alone on a dump, best of `reps`, on
//! 1 and 2 threads: `cargo run --release --example hydro_bench -- DUMP [reps]`. The companion of
//! gravity_bench: the minimum over repetitions is the figure that survives a noisy machine,
//! and running the passes alone (under callgrind too) shows what a change to one of them buys.
//! The force pass reads the density pass's ρ, Ω, ζ with an isothermal c_s = 1, P = ρ.
//! With RECON=1 in the environment both passes do the viscosity's velocity reconstruction
//! (`av_reconstruct`): the gradient in the density pass, the reconstructed jump in the force.
//! The density pass computes the viscosity switch's source, as in a run, unless NOSWITCH=1
//! (with a made-up acceleration field a = −x, so that ∇·a has work to do).
use sph::hydro::density::{DensityIn, DensityOut, SwitchIn, density};
use sph::hydro::force::{ForceIn, ForceOpts, ForceOut, force};
use sph::io::snapshot::read_state;
use sph::kernel::KernelKind;
use sph::particles::V3;
use sph::tree::Tree;
use std::time::Instant;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let path = a.get(1).expect("usage: hydro_bench DUMP [reps]");
    let reps: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let mut st = read_state(std::path::Path::new(path)).unwrap();
    let (mut tree, order) = Tree::build(&st.parts.pos);
    st.parts.permute(&order);
    tree.refit(&st.parts.pos, &st.parts.h);
    let (kernel, hfact, tolh) = (KernelKind::Cubic, 1.2, 1e-4);
    let recon = std::env::var("RECON").is_ok_and(|v| v == "1");
    let switch = !std::env::var("NOSWITCH").is_ok_and(|v| v == "1");
    let acc: Vec<V3> = st.parts.pos.iter().map(|x| -x).collect();
    let run_density = |st: &sph::state::State, tree: &Tree, out: &mut DensityOut| {
        let din = DensityIn {
            kernel,
            hfact,
            tolh,
            gravity: true,
            gradv: recon,
            switch: switch.then_some(SwitchIn {
                acc: &acc,
                ext: &[],
            }),
            active: None,
        };
        density(&st.parts, tree, &st.domain, &din, out).unwrap()
    };
    // converge h once, so that every timed pass does the work of a step
    let mut d = DensityOut::default();
    run_density(&st, &tree, &mut d);
    st.parts.h.copy_from_slice(&d.h);
    tree.refit(&st.parts.pos, &st.parts.h);
    let n = st.parts.len();
    let best = |f: &mut dyn FnMut()| {
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let cs = vec![1.0; n];
    let opts = ForceOpts {
        beta: 2.0,
        energy: false,
        alphau: 0.0,
        cond_vsig_velocity: true,
        kernel,
        gravity_g: Some(1.0),
        reconstruct: recon.then_some(1.0 / hfact),
    };
    let fin = ForceIn {
        rho: &d.rho,
        omega: &d.omega,
        pressure: &d.rho,
        cs: &cs,
        zeta: &d.zeta,
        gradv: &d.gradv,
        active: None,
        bins: None,
    };
    let mut one = (0.0, 0.0);
    for nt in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(nt)
            .build()
            .unwrap();
        let mut d2 = DensityOut::default();
        let td = best(&mut || pool.install(|| run_density(&st, &tree, &mut d2)));
        let mut fo = ForceOut::default();
        let tf =
            best(&mut || pool.install(|| force(&st.parts, &tree, &st.domain, &fin, opts, &mut fo)));
        if nt == 1 {
            one = (td, tf);
        }
        println!(
            "threads {nt}: N = {n}, best of {reps}: density {:.1} ms ({:.0}% efficient), force {:.1} ms ({:.0}%) per pass",
            td * 1e3,
            100.0 * one.0 / (nt as f64 * td),
            tf * 1e3,
            100.0 * one.1 / (nt as f64 * tf)
        );
    }
}
