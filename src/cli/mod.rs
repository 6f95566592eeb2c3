//! One file per `brule` subcommand: argument parsing (clap) and wiring of library pieces.
//! Each exposes `Args` (or `Command`) and `run(..) -> anyhow::Result<ExitCode>`.

pub mod analyze;
pub mod detect;
pub mod experiment;
pub mod plan;
pub mod run;
pub mod trial;

/// Logs to stderr through `tracing`; `RUST_LOG` overrides the default level (info, with the
/// DDS stack's shutdown noise silenced, and the pipeline's progress lines at warn: `brule run`
/// prints those on stdout itself). Colour codes only when stderr is a terminal, so that
/// redirected logs are plain text.
pub fn init_tracing() {
    use std::io::IsTerminal;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new(
            "info,brule::runtime::stages=warn,rustdds=off,ros2_client=warn",
        )
    });
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .try_init();
}
