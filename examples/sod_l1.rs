//! Print the Sod L1 errors of a dump: `cargo run --release --example sod_l1 -- DUMP`.
use sph::exact::riemann::{GasState, Riemann, l1_errors};
fn main() {
    let path = std::env::args().nth(1).expect("usage: sod_l1 DUMP");
    let st = sph::io::snapshot::read_state(std::path::Path::new(&path)).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let r = Riemann::new(
        GasState {
            rho: 1.0,
            u: 0.0,
            p: 1.0,
        },
        GasState {
            rho: 0.125,
            u: 0.0,
            p: 0.1,
        },
        st.eos.gamma(),
    );
    let e = l1_errors(&st, &r, -0.4, 0.4);
    println!(
        "t = {} L1(rho) = {:.4e} L1(vx) = {:.4e} L1(P) = {:.4e}",
        st.time, e[0], e[1], e[2]
    );
}
