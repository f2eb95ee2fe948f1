//! The `sph` binary: parse the command line, call the library, and turn any error into one line
//! and an exit code (2 for bad input, 1 for a failed run).

use clap::Parser;

fn main() {
    let cli = sph::cli::Cli::parse();
    if let Err(e) = sph::cli::main_with(cli) {
        eprintln!("error: {e}");
        std::process::exit(e.exit_code());
    }
}
