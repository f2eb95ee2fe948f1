//! The entry points the fuzz targets (`fuzz/`, `cargo fuzz`) and their regression tests
//! (`tests/fuzz_corpus.rs`) drive: each takes arbitrary bytes and must return, with an error or
//! a value, without panicking and without allocating more than the input justifies.

use std::path::Path;

/// Bytes as a dump: parse, then turn into a state (which checks every particle).
pub fn dump(data: &[u8]) {
    if let Ok(d) = crate::io::dump::Dump::from_bytes(data) {
        let _ = crate::io::snapshot::from_dump(&d, Path::new("fuzz-input"));
    }
}

/// Bytes as a `.in` file: parse and validate; an error must be one line.
pub fn infile(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data)
        && let Err(e) = crate::params::Params::parse(text, Path::new("fuzz.in"))
    {
        let s = e.to_string();
        assert!(!s.contains('\n'), "multi-line error: {s:?}");
    }
}
