//! `brule analyze` (placeholder until its issue lands: it exits with an error, never pretends).
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`brule analyze` is not built yet")
}
