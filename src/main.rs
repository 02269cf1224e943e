//! The `pbrcl` command line: one subcommand per job (see [`cli`]).

use std::process::ExitCode;

mod cli;

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    match cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Escapes a file name carries are shown, not obeyed (issue 24).
            let m = format!("error: {e:#}{}", cli::smooth::fix_lines(&e));
            eprintln!("{}", pbrcl::params::terminal_safe(&m));
            ExitCode::FAILURE
        }
    }
}
