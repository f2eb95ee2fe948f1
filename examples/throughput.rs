//! Particle-updates per second for the Sod tube at N ≈ 10⁵ on 1 and 2 threads:
//! `cargo run --release --example throughput [-- nx kernel steps]` (defaults 160 cubic 20).
//! updates/s = N × steps / wall of the steps (start-up derivatives excluded, as in the Phantom
//! reference, which subtracts an nmax = 0 run).

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let nx: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(160);
    let kernel = a.get(2).cloned().unwrap_or_else(|| "cubic".into());
    let steps: i64 = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(20);
    let hfact = if kernel == "quintic" { 1.0 } else { 1.2 };
    for nt in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(nt)
            .build()
            .unwrap();
        let mut walls = [0.0; 2];
        let mut npart = 0;
        for (k, nmax) in [0i64, steps].iter().enumerate() {
            let dir = std::env::temp_dir().join(format!("sph-tp-{nt}-{k}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(
                dir.join("tp.setup"),
                format!("scene = \"sod\"\nnx = {nx}\nkernel = \"{kernel}\"\nhfact = {hfact:?}\ntmax = 0.2\ndtmax = 0.2\n"),
            )
            .unwrap();
            sph::setup::run_setup("sod", &dir.join("tp")).unwrap();
            let inp = dir.join("tp.in");
            let text = std::fs::read_to_string(&inp)
                .unwrap()
                .replace("nmax =          -1", &format!("nmax = {nmax:>11}"));
            std::fs::write(&inp, text).unwrap();
            let s = pool.install(|| {
                sph::simulation::run(&inp, &sph::simulation::RunOptions { quiet: true }).unwrap()
            });
            walls[k] = s.wall;
            npart = s.npart;
            let _ = std::fs::remove_dir_all(&dir);
        }
        let w = walls[1] - walls[0];
        println!(
            "threads {nt}: N = {npart}, {steps} steps in {w:.2} s (start-up {:.2} s): {:.3e} particle-updates/s",
            walls[0],
            npart as f64 * steps as f64 / w
        );
    }
}
