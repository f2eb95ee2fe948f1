//! Any bytes given to the dump reader: an error or a state, never a panic, a hang, or an
//! allocation beyond what the bytes hold (run with -malloc_limit_mb).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    sph::io::fuzz::dump(data);
});
