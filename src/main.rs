//! `boresight`: one binary, whose subcommands are the process roles
//! (`publisher`, `calibrator`, `integrator`) and the launcher (`demo`).
//! `main` only parses arguments and hands over to the role's `run`.

mod bench_cli;
mod cli;
mod evaluation;
mod exit;
mod launcher;
mod report;

fn main() -> std::process::ExitCode {
    // iceoryx2 warns that no config file was loaded; the defaults plus our prefix are intended.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    cli::main()
}
