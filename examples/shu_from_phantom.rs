//! The `shu` scene on Phantom's own particle placement (issue 16, the Shu item): Phantom's t = 0
//! r2sphere dump (same R, ρ ∝ r⁻², r_core, close-packed lattice, 32 799 particles) with its
//! particle mass set to (M_SIS − M_seed)/N, the isothermal EOS at its c_s² and a 2e-3 Msun seed
//! sink (h_acc 5 au) at the centre — the reference's seeded SIS run — so that the particle
//! placement can be told apart from the integration. By hand:
//!
//!     sph setup shu c                       # in an empty directory: c.setup, c.in
//!     cargo run --release --example shu_from_phantom -- \
//!         ../shared/reference/phantom/r2sphere_n30k_dump00000_t0 DIR   # overwrites DIR/c_00000.tmp
//!     sph run c.in                          # (ind_timesteps = T appended, for the figure quoted)
//!
//! then the median of the 2-kyr linear-fit rates 2–20 kyr of c01.sink against 0.975 c_s³/G.
use sph::io::snapshot;
use sph::particles::Sink;
use std::path::Path;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let (src, dir) = (Path::new(&a[0]), Path::new(&a[1]));
    let mut st = snapshot::read_state(src).unwrap();
    let cs2 = st.eos.polyk();
    let r = 0.05 * sph::units::PC / sph::units::AU;
    let msis = 2.0 * cs2 * r / st.units.g_code();
    let seed = 2e-3;
    let n = st.parts.len();
    st.parts.massoftype[0] = (msis - seed) / n as f64;
    st.eos = sph::eos::Eos::Isothermal { cs2 };
    st.sinks.push(Sink {
        mass: seed,
        h_acc: 5.0,
        ..Default::default()
    });
    st.fresh_start = true;
    println!("N = {n}, M_SIS = {msis:.5}, cs2 = {cs2:.6e}");
    // the header's run parameters: the shu .in's (sph setup shu)
    let hp = sph::params::Params {
        dtmax: 6463.71833,
        ..Default::default()
    }
    .header_params();
    let d = snapshot::to_dump(&st, &hp, true, &snapshot::fileid(true, true, "x"));
    let mut f = std::fs::File::create(dir.join("c_00000.tmp")).unwrap();
    d.write_to(&mut f).unwrap();
}
