//! Criterion bench of one tree-gravity evaluation (softened, θ = 0.5) on uniform spheres of
//! 10⁴ and 10⁵ particles; 10⁶ by hand: `SPH_BENCH_1E6=1 cargo bench --bench gravity`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use sph::gravity::fmm::softened;
use sph::setup::sphere::random_uniform_sphere;

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("gravity");
    g.sample_size(10);
    let mut sizes = vec![10_000, 100_000];
    if std::env::var("SPH_BENCH_1E6").is_ok() {
        sizes.push(1_000_000);
    }
    for n in sizes {
        let (p, tree) = random_uniform_sphere(n, 0x2545F4914F6CDD1D);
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
