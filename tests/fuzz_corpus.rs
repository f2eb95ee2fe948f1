//! The inputs the fuzzers (`fuzz/`, `cargo fuzz`) found or kept, replayed: each must give a
//! value or an error, without a panic, a hang or an allocation beyond the input's size.

use std::path::Path;

fn replay(dir: &str, f: fn(&[u8])) {
    let d = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_corpus")
        .join(dir);
    let mut n = 0;
    for e in std::fs::read_dir(&d).unwrap() {
        let p = e.unwrap().path();
        let bytes = std::fs::read(&p).unwrap();
        let t = std::time::Instant::now();
        f(&bytes);
        assert!(
            t.elapsed().as_secs() < 5,
            "{} took {:?}",
            p.display(),
            t.elapsed()
        );
        n += 1;
    }
    assert!(n > 0, "no inputs in {}", d.display());
}

#[test]
fn dump_reader_corpus() {
    replay("dump", sph::io::fuzz::dump);
}

#[test]
fn in_parser_corpus() {
    replay("in", sph::io::fuzz::infile);
}
