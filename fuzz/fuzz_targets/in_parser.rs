//! Any text given to the `.in` parser: parameters or a one-line error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    sph::io::fuzz::infile(data);
});
