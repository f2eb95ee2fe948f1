//! Tree-gravity force error against direct summation for a uniform sphere (diagnostic):
//! `grav_err N theta...`.
use sph::gravity::{direct::direct, fmm::softened};
use sph::setup::sphere::random_uniform_sphere;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a[1].parse().unwrap();
    let (p, tree) = random_uniform_sphere(n, 0x9E3779B97F4A7C15);
    let t = std::time::Instant::now();
    let (ad, _) = direct(&p, 1.0);
    let tdir = t.elapsed().as_secs_f64();
    for th in a[2..].iter().map(|x| x.parse::<f64>().unwrap()) {
        let (mut acc, mut pot) = (Vec::new(), Vec::new());
        let t = std::time::Instant::now();
        softened(&p, &tree, th, 1.0, &mut acc, &mut pot);
        let tt = t.elapsed().as_secs_f64();
        let mut s2 = 0.0;
        let mut mx: f64 = 0.0;
        for i in 0..n {
            let e = (acc[i] - ad[i]).norm() / ad[i].norm();
            s2 += e * e;
            mx = mx.max(e);
            if std::env::var("GDEBUG").is_ok() && e > 3e-3 {
                eprintln!(
                    "  err {e:.3e} r = {:.3} |a| = {:.3e} |da| = {:.3e}",
                    p.pos[i].norm(),
                    ad[i].norm(),
                    (acc[i] - ad[i]).norm()
                );
            }
        }
        println!(
            "theta {th}: rms {:.3e} max {mx:.3e}  tree {tt:.3} s direct {tdir:.3} s",
            (s2 / n as f64).sqrt()
        );
    }
}
