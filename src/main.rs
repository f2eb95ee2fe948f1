//! The `sph` binary: parse the command line, call the library, and turn any error into one line
//! and an exit code (2 for bad input, 1 for a failed run).

use clap::Parser;

fn main() {
    let cli = sph::cli::Cli::parse();
    let session = sph::ranks::init();
    if let Err(e) = sph::cli::main_with(cli) {
        let w = sph::ranks::world();
        let line = if w.is_root() {
            format!("error: {e}\n")
        } else {
            // an error every rank reached is printed once, by rank 0, which stops the others
            // first; one this rank alone reached is printed here after that pause
            std::thread::sleep(std::time::Duration::from_millis(300));
            format!("error: rank {}: {e}\n", w.rank())
        };
        // (one write: under mpirun, output forwarded in pieces could be split by the lines
        // MPI_Abort prints)
        use std::io::Write;
        let mut err = std::io::stderr().lock();
        let _ = err.write_all(line.as_bytes());
        let _ = err.flush();
        drop(err);
        w.abort(e.exit_code());
        std::process::exit(e.exit_code());
    }
    // (MPI is finalised here, after the command, when built with it)
    let _ = &session;
}
