//! The `pbrcl` command line: one subcommand per job (see [`cli`]).

use std::process::ExitCode;

mod cli;

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    match cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}{}", cli::smooth::fix_lines(&e));
            ExitCode::FAILURE
        }
    }
}
