//! Compare the potential stored in two dumps with direct summation (diagnostic):
//! `pot_check DUMP_A DUMP_B` (matched by iorig).
use sph::io::snapshot::read_state;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sa = read_state(std::path::Path::new(&a[1])).unwrap();
    let sb = read_state(std::path::Path::new(&a[2])).unwrap();
    let (_, pd) = sph::gravity::direct::direct(&sa.parts, 1.0);
    let mut idb = vec![0usize; sb.parts.len()];
    for (i, &id) in sb.parts.iorig.iter().enumerate() {
        idb[(id - 1) as usize] = i;
    }
    let mut ra = Vec::new();
    let mut rb = Vec::new();
    let mut bins = vec![(0.0, 0.0, 0usize); 12];
    for i in 0..sa.parts.len() {
        let j = idb[(sa.parts.iorig[i] - 1) as usize];
        let d = 0.5 * sa.parts.mass(i) * pd[i];
        let ea = sa.derived.poten[i] / d - 1.0;
        let eb = sb.derived.poten[j] / d - 1.0;
        ra.push(ea.abs());
        rb.push(eb.abs());
        let k = ((sa.parts.pos[i].norm() / 1000.0) as usize).min(11);
        bins[k].0 += ea;
        bins[k].1 += eb;
        bins[k].2 += 1;
    }
    ra.sort_by(f64::total_cmp);
    rb.sort_by(f64::total_cmp);
    println!(
        "median |A/direct - 1| = {:.3e}, |B/direct - 1| = {:.3e}",
        ra[ra.len() / 2],
        rb[rb.len() / 2]
    );
    for (k, b) in bins.iter().enumerate() {
        if b.2 > 0 {
            println!(
                "r ~ {:>5} au: mean A/direct-1 {:+.3e}  B/direct-1 {:+.3e}  (n = {})",
                k * 1000,
                b.0 / b.2 as f64,
                b.1 / b.2 as f64,
                b.2
            );
        }
    }
}
