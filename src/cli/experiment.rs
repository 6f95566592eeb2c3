//! `brule experiment ...` (placeholder until its issue lands: it exits with an error).
use std::process::ExitCode;

#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Generate the paper's 66 environments.
    Generate,
}

pub fn run(_command: Command) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`brule experiment` is not built yet")
}
