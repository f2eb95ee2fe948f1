//! Wall time of one tree-gravity evaluation (FMM, no softening pass) on a dump, best of
//! `reps`, on 1 and 2 threads: `cargo run --release --example gravity_bench -- DUMP [theta reps]`.
//! Gravity is the largest pass of a self-gravitating step, and the minimum over repetitions is
//! the figure that survives a noisy machine.
use sph::gravity::fmm::gravity;
use sph::io::snapshot::read_state;
use sph::tree::Tree;
use std::time::Instant;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let path = a.get(1).expect("usage: gravity_bench DUMP [theta reps]");
    let theta: f64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.5);
    let reps: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(10);
    let mut st = read_state(std::path::Path::new(path)).unwrap();
    let (mut tree, order) = Tree::build(&st.parts.pos);
    st.parts.permute(&order);
    tree.refit(&st.parts.pos, &st.parts.h);
    let n = st.parts.len();
    for nt in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(nt)
            .build()
            .unwrap();
        let (mut acc, mut pot) = (Vec::new(), Vec::new());
        let mut best = f64::INFINITY;
        for _ in 0..reps {
            let t = Instant::now();
            pool.install(|| gravity(&st.parts, &tree, theta, 1.0, &mut acc, &mut pot));
            best = best.min(t.elapsed().as_secs_f64());
        }
        println!(
            "threads {nt}: N = {n}, theta = {theta}: {:.1} ms per evaluation (best of {reps}), {:.3e} particles/s",
            best * 1e3,
            n as f64 / best
        );
    }
}
