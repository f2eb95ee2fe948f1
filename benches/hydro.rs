//! Criterion benches of the hot passes on a uniform periodic close-packed box of 10⁵ particles:
//! tree build, neighbour-candidate search per leaf, the density (h–ρ) pass and the force pass.

use criterion::{Criterion, criterion_group, criterion_main};
use sph::boundary::Domain;
use sph::hydro::density::{DensityIn, DensityOut, density};
use sph::hydro::force::{ForceIn, ForceOpts, ForceOut, force};
use sph::kernel::KernelKind;
use sph::particles::{IGAS, Particles, V3};
use sph::setup::lattice::{close_packed, dy_of, dz_of, even_count};
use sph::tree::{Tree, candidates};

fn setup() -> (Particles, Domain) {
    let nx = 44;
    let dx = 1.0 / nx as f64;
    let (ny, nz) = (even_count(1.0, dy_of(dx)), even_count(1.0, dz_of(dx)));
    let l = V3::new(1.0, ny as f64 * dy_of(dx), nz as f64 * dz_of(dx));
    let pts = close_packed(-0.5 * l, nx, ny, nz, dx);
    let mut p = Particles::default();
    p.massoftype[0] = l.product() / pts.len() as f64;
    let h = 1.2 * p.massoftype[0].cbrt();
    for (k, x) in pts.iter().enumerate() {
        let v = V3::new((7.0 * x[1]).sin(), (5.0 * x[2]).cos(), 0.1 * (k % 7) as f64);
        p.push(*x, v, h, IGAS);
        p.u.push(1.0 + 0.1 * (3.0 * x[0]).sin());
    }
    let dom = Domain {
        min: -0.5 * l,
        max: 0.5 * l,
        periodic: [true; 3],
    };
    (p, dom)
}

fn benches(c: &mut Criterion) {
    let (mut p, dom) = setup();
    let n = p.len();
    eprintln!("particles: {n}");
    let mut g = c.benchmark_group("hydro");
    g.sample_size(10);
    g.bench_function("tree_build", |b| b.iter(|| Tree::build(&p.pos)));
    let (mut tree, order) = Tree::build(&p.pos);
    p.permute(&order);
    tree.refit(&p.pos, &p.h);
    g.bench_function("neighbour_candidates_all_leaves", |b| {
        let (mut st, mut out) = (Vec::new(), Vec::new());
        b.iter(|| {
            let mut tot = 0;
            for &l in &tree.leaves {
                let nd = &tree.nodes[l as usize];
                candidates(
                    &tree,
                    &dom,
                    &nd.centre(),
                    &nd.half(),
                    2.4 * nd.hmax,
                    0.0,
                    &mut st,
                    &mut out,
                );
                tot += out.len();
            }
            tot
        })
    });
    let mut d = DensityOut::default();
    density(&p, &tree, &dom, &DensityIn::plain(1.2, 1e-4), &mut d).unwrap();
    p.h.copy_from_slice(&d.h);
    tree.refit(&p.pos, &p.h);
    g.bench_function("density", |b| {
        b.iter(|| density(&p, &tree, &dom, &DensityIn::plain(1.2, 1e-4), &mut d).unwrap())
    });
    let pressure: Vec<f64> = (0..n).map(|i| 2.0 / 3.0 * d.rho[i] * p.u[i]).collect();
    let cs: Vec<f64> = (0..n).map(|i| (10.0 / 9.0 * p.u[i]).sqrt()).collect();
    let fin = ForceIn {
        rho: &d.rho,
        omega: &d.omega,
        pressure: &pressure,
        cs: &cs,
        zeta: &[],
        gradv: &[],
        active: None,
        bins: None,
    };
    let opts = ForceOpts {
        beta: 2.0,
        energy: true,
        alphau: 1.0,
        cond_vsig_velocity: false,
        kernel: KernelKind::Cubic,
        gravity_g: None,
        reconstruct: None,
    };
    let mut fo = ForceOut::default();
    g.bench_function("force", |b| {
        b.iter(|| force(&p, &tree, &dom, &fin, opts, &mut fo))
    });
    g.finish();
}

// plots off: criterion's own charts need a system font lookup that our plotters features replace
criterion_group! {
    name = hydro;
    config = Criterion::default().without_plots();
    targets = benches
}
criterion_main!(hydro);
