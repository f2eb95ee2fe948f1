//! Criterion bench of one tree-gravity evaluation (softened, θ = 0.5) on uniform spheres of
//! 10⁴ and 10⁵ particles; 10⁶ by hand: `SPH_BENCH_1E6=1 cargo bench --bench gravity`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use sph::gravity::fmm::softened;
use sph::particles::{IGAS, Particles, V3};
use sph::tree::Tree;

fn sphere(n: usize) -> (Particles, Tree) {
    let mut s = 0x2545F4914F6CDD1Du64;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut p = Particles::default();
    p.massoftype[0] = 1.0 / n as f64;
    let h = 1.2 * (p.massoftype[0] / (3.0 / (4.0 * std::f64::consts::PI))).cbrt();
    while p.len() < n {
        let x = V3::new(2.0 * rnd() - 1.0, 2.0 * rnd() - 1.0, 2.0 * rnd() - 1.0);
        if x.norm() < 1.0 {
            p.push(x, V3::zeros(), h, IGAS);
        }
    }
    let (mut tree, order) = Tree::build(&p.pos);
    p.permute(&order);
    tree.refit(&p.pos, &p.h);
    (p, tree)
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("gravity");
    g.sample_size(10);
    let mut sizes = vec![10_000, 100_000];
    if std::env::var("SPH_BENCH_1E6").is_ok() {
        sizes.push(1_000_000);
    }
    for n in sizes {
        let (p, tree) = sphere(n);
        let (mut acc, mut pot) = (Vec::new(), Vec::new());
        g.bench_with_input(BenchmarkId::new("fmm_theta0.5", n), &n, |b, _| {
            b.iter(|| softened(&p, &tree, 0.5, 1.0, &mut acc, &mut pot))
        });
    }
    g.finish();
}

criterion_group! {
    name = gravity;
    config = Criterion::default().without_plots();
    targets = benches
}
criterion_main!(gravity);
