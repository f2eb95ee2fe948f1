//! The `sph` binary: parse the command line, call the library, and turn any error into one line
//! and an exit code (2 for bad input, 1 for a failed run).

use clap::Parser;

fn main() {
    let cli = sph::cli::Cli::parse();
    let session = sph::ranks::init();
    if let Err(e) = sph::cli::main_with(cli) {
        let w = sph::ranks::world();
        if w.is_root() {
            eprintln!("error: {e}");
        } else {
            // an error every rank reached is printed once, by rank 0, which stops the others
            // first; one this rank alone reached is printed here after that pause
            std::thread::sleep(std::time::Duration::from_millis(300));
            eprintln!("error: rank {}: {e}", w.rank());
        }
        w.abort(e.exit_code());
        std::process::exit(e.exit_code());
    }
    // (MPI is finalised here, after the command, when built with it)
    let _ = &session;
}
