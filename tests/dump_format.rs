//! Dumps: the golden tiny dump byte for byte, round trips, Phantom's own dumps, bad files.

mod common;
use sph::boundary::Domain;
use sph::eos::Eos;
use sph::io::dump::Dump;
use sph::io::snapshot::{HeaderParams, from_dump, read_state, read_state_part, to_dump};
use sph::particles::{IGAS, Particles, Sink, V3};
use sph::state::State;
use sph::units::Units;
use std::path::Path;

/// The worked example of phantom-formats.md §1.12.
fn tiny_state() -> State {
    let mut p = Particles::default();
    p.massoftype[0] = 0.001;
    p.push(V3::new(0.1, 0.0, 0.0), V3::new(0.0, 1.0, 0.0), 0.2, IGAS);
    p.push(V3::new(-0.1, 0.05, 0.0), V3::new(0.0, -1.0, 0.0), 0.2, IGAS);
    let units = Units {
        udist: 3.086e17,
        umass: 1.9891e33,
        utime: 14881140623620.354,
    };
    let mut st = State::new(
        p,
        Domain::open(),
        units,
        Eos::Isothermal { cs2: RK2 / 1.5 },
        1.2,
    );
    st.time = 0.5;
    st.rhozero = 1.0;
    st.gravity = true;
    st.derived.divv = vec![-0.5, 0.25];
    st.derived.poten = vec![-1e-3, -2e-3];
    st.sinks.push(Sink {
        mass: 0.5,
        h_acc: 0.005,
        maccreted: 0.1,
        ..Default::default()
    });
    st
}

fn tiny_hp() -> HeaderParams {
    HeaderParams {
        dtmax: 0.01,
        tolh: 1e-4,
        c_cour: 0.3,
        c_force: 0.25,
        alpha: 0.0,
        alphau: 1.0,
        curlv: false,
        switch: false,
    }
}

/// The golden file stores RK2 = 0.015000000000000003 (Phantom's own rounding of 1.5 polyk).
const RK2: f64 = 0.015000000000000003;

const TINY_ID: &str = "FT:Phantom:2026.0.1:f68ddd7 (hydro+grav): 14/12/2025 12:00:00.0";

#[test]
fn tiny_dumps_byte_identical_to_phantoms_writer() {
    let Some(dir) = common::reference_dir() else {
        return;
    };
    let st = tiny_state();
    let full = to_dump(&st, &tiny_hp(), true, TINY_ID).to_bytes();
    let golden = std::fs::read(dir.join("tiny/tiny_00000")).unwrap();
    assert_eq!(full.len(), 3848);
    assert!(
        full == golden,
        "full dump differs from Phantom's golden file"
    );
    let small = to_dump(&st, &tiny_hp(), false, &TINY_ID.replacen('F', "S", 1)).to_bytes();
    let golden = std::fs::read(dir.join("tiny/tinysmall_00000")).unwrap();
    assert_eq!(small.len(), 3136);
    assert!(
        small == golden,
        "small dump differs from Phantom's golden file"
    );
}

#[test]
fn dump_round_trip_is_bit_identical() {
    let st = tiny_state();
    let bytes = to_dump(&st, &tiny_hp(), true, TINY_ID).to_bytes();
    let d = Dump::from_bytes(&bytes).unwrap();
    assert_eq!(d.to_bytes(), bytes);
    let st2 = from_dump(&d, Path::new("tiny")).unwrap();
    let again = to_dump(&st2, &tiny_hp(), true, TINY_ID).to_bytes();
    assert_eq!(again, bytes);
}

#[test]
fn phantom_dumps_load() {
    let Some(dir) = common::reference_dir() else {
        return;
    };
    let t0 = read_state(&dir.join("r2sphere_n30k_dump00000_t0")).unwrap();
    assert_eq!(t0.parts.len(), 32799);
    assert!(t0.gravity && t0.sinks.is_empty());
    assert!((t0.parts.massoftype[0] - 6.0977e-5).abs() < 1e-8);
    assert_eq!(t0.eos.ieos(), 8);
    assert!((t0.units.udist - 1.496e13).abs() < 1.0);
    let s8 = read_state(&dir.join("r2sphere_n30k_dump00008_sink")).unwrap();
    assert_eq!(s8.sinks.len(), 1);
    assert!((s8.sinks[0].mass - 0.1157).abs() < 1e-4);
    assert!((s8.sinks[0].h_acc - 5.0).abs() < 1e-12);
    assert!((s8.time - 65815.98224).abs() < 1e-3);
    let accreted = s8.parts.h.iter().filter(|&&h| h < 0.0).count();
    assert_eq!(accreted, 1897);
    let sod = read_state(&dir.join("sod_nx64_dump_t0.2")).unwrap();
    assert_eq!(sod.eos.ieos(), 2);
    assert!(sod.parts.count_of_type(3) > 0 && sod.parts.u.len() == sod.parts.len());
    // every header value and array survives our reader and writer unchanged
    for f in [
        "r2sphere_n30k_dump00000_t0",
        "r2sphere_n30k_dump00008_sink",
        "sod_nx64_dump_t0.2",
    ] {
        let bytes = std::fs::read(dir.join(f)).unwrap();
        let d = Dump::from_bytes(&bytes).unwrap();
        assert!(d.to_bytes() == bytes, "{f}: re-written bytes differ");
    }
}

#[test]
fn bad_dumps_give_one_line_errors() {
    let st = tiny_state();
    let bytes = to_dump(&st, &tiny_hp(), true, TINY_ID).to_bytes();
    let dir = common::scratch("baddump");
    for (name, data) in [
        ("empty", vec![]),
        ("truncated", bytes[..bytes.len() - 10].to_vec()),
        ("garbage", b"hello world, not a dump at all".to_vec()),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, &data).unwrap();
        let e = read_state(&p).unwrap_err().to_string();
        assert!(e.contains(name) && !e.contains('\n'), "{e}");
    }
    // a header claiming 10^12 particles must not allocate them
    let mut d = Dump::from_bytes(&bytes).unwrap();
    d.blocks[0].n = 1_000_000_000_000;
    let mut huge = d.to_bytes();
    huge.truncate(huge.len() - 200);
    assert!(Dump::from_bytes(&huge).is_err());
    // NaN in the initial conditions is refused
    let mut st2 = tiny_state();
    st2.parts.pos[0][0] = f64::NAN;
    let d = to_dump(&st2, &tiny_hp(), true, TINY_ID);
    let e = from_dump(&d, Path::new("nan_dump"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not finite"), "{e}");
}

/// A dump read in parts, as the ranks of a distributed run read it (each its share, the rest
/// of every array passed over unread), gives the particles of the whole read, in order; from
/// a Phantom dump and from the same dump as Phantom's MPI build would write it on 3 ranks
/// (shares that straddle the ranks' blocks), and with errors naming the file's particle.
#[test]
fn a_dump_read_in_parts_gives_the_whole_dumps_particles() {
    let Some(dir) = common::reference_dir() else {
        return;
    };
    let path = dir.join("r2sphere_n30k_dump00008_sink");
    let whole = read_state(&path).unwrap();
    let n = whole.parts.len();
    let d = Dump::from_bytes(&std::fs::read(&path).unwrap()).unwrap();
    let tmp = std::env::temp_dir().join(format!("sph_parts_{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let mpi = tmp.join("mpi3_00008");
    let mut bytes = Vec::new();
    d.write_ranks_to(&mut bytes, 3).unwrap();
    std::fs::write(&mpi, &bytes).unwrap();
    for file in [&path, &mpi] {
        // the whole file read record by record is the one read from its bytes
        let streamed = Dump::read_file(file, None).unwrap();
        assert!(streamed.to_bytes() == d.to_bytes(), "{}", file.display());
        for parts in [1, 2, 5, 7] {
            let mut got = Particles::default();
            for k in 0..parts {
                let want = n * k / parts..n * (k + 1) / parts;
                let st = read_state_part(file, want.clone()).unwrap();
                assert_eq!(st.parts.len(), want.len());
                assert_eq!(st.sinks.len(), whole.sinks.len());
                assert_eq!(st.parts.alpha.len(), want.len());
                got.pos.extend_from_slice(&st.parts.pos);
                got.vel.extend_from_slice(&st.parts.vel);
                got.h.extend_from_slice(&st.parts.h);
                got.iorig.extend_from_slice(&st.parts.iorig);
                got.alpha.extend_from_slice(&st.parts.alpha);
            }
            assert!(got.pos == whole.parts.pos && got.vel == whole.parts.vel);
            assert!(got.h == whole.parts.h && got.iorig == whole.parts.iorig);
            assert!(got.alpha == whole.parts.alpha);
        }
        // a share past the end holds none; one running past it is clipped
        let tail = read_state_part(file, n - 3..n + 10).unwrap();
        assert_eq!(tail.parts.pos, whole.parts.pos[n - 3..]);
    }
    // a bad entry in the second half is named by its place in the file, not in the share
    let mut bad = d.clone();
    if let Some((_, sph::io::dump::Data::R4(h))) =
        bad.blocks[0].arrays.iter_mut().find(|(t, _)| t == "h")
    {
        h[20_000] = 0.0;
    }
    let badf = tmp.join("bad_00008");
    std::fs::write(&badf, bad.to_bytes()).unwrap();
    let e = read_state_part(&badf, n / 2..n).unwrap_err().to_string();
    assert!(
        e.contains("particle 20001:") && e.contains("bad_00008"),
        "{e}"
    );
    std::fs::remove_dir_all(&tmp).ok();
}
