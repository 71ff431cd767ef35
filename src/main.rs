//! `boresight`: one binary, whose subcommands are the process roles
//! (`publisher`, `calibrator`, `integrator`) and the launcher (`demo`).
//! `main` only parses arguments and hands over to the role's `run`.

mod bench_cli;
mod cli;
mod evaluation;
mod exit;
mod launcher;
mod report;

/// Logs: `tracing` events on standard error, filtered by `RUST_LOG` (default `info`; iceoryx2
/// at `error` unless RUST_LOG names it: its "no config file" warning is expected, our prefix
/// and defaults are the configuration).
fn init_logs() {
    use tracing_subscriber::EnvFilter;
    let rust_log = std::env::var("RUST_LOG").unwrap_or_default();
    let names_iceoryx2 = rust_log.contains("iceoryx2");
    let filter = if rust_log.trim().is_empty() {
        EnvFilter::new("info,iceoryx2=error")
    } else if names_iceoryx2 {
        EnvFilter::new(&rust_log)
    } else {
        EnvFilter::new(format!("{rust_log},iceoryx2=error"))
    };
    // iceoryx2's own gate sits in front of `tracing`: open it when RUST_LOG asks for it.
    iceoryx2::prelude::set_log_level_from_env_or(if names_iceoryx2 {
        iceoryx2::prelude::LogLevel::Trace
    } else {
        iceoryx2::prelude::LogLevel::Error
    });
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .try_init();
}

fn main() -> std::process::ExitCode {
    init_logs();
    cli::main()
}
