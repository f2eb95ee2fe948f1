//! Print the Sod L1 errors of a dump: `cargo run --release --example sod_l1 -- DUMP`.
use sph::exact::riemann::{Riemann, l1_errors};
fn main() {
    let path = std::env::args().nth(1).expect("usage: sod_l1 DUMP");
    let st = sph::io::snapshot::read_state(std::path::Path::new(&path)).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let r = Riemann::sod(st.eos.gamma());
    let e = l1_errors(&st, &r, -0.4, 0.4);
    println!(
        "t = {} L1(rho) = {:.4e} L1(vx) = {:.4e} L1(P) = {:.4e}",
        st.time, e[0], e[1], e[2]
    );
}
