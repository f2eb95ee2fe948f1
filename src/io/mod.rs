//! Files: Fortran records, Phantom dumps, `.ev` and `.in` text formats, atomic writes.

pub mod atomic;
pub mod dump;
pub mod dump_ranks;
pub mod ev;
pub mod fits;
pub mod fortran;
pub mod fortran_fmt;
pub mod fuzz;
pub mod infile;
pub mod naming;
pub mod sinkfile;
pub mod snapshot;
