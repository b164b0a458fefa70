//! `wisp`: parses the command line, runs its command (src/cli/), and exits with its status.

mod cli;

use clap::{CommandFactory, FromArgMatches};

fn main() {
    let matches = cli::Cli::command().get_matches();
    let command = cli::Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    match cli::run(command, &matches) {
        Ok(cli::Outcome::Done) => {}
        Ok(cli::Outcome::Interrupted) => std::process::exit(cli::EXIT_INTERRUPTED),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(1);
        }
    }
}
