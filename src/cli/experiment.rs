//! `brule experiment ...`: the paper's simulation experiments (issue 3).
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use crate::experiments::generate::{self, ClusterBox, GeneratorOptions, SemanticVariant};

/// The experiment subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Generate the paper's 66 environments (map files + manifest.yaml) into a directory.
    Generate(GenerateArgs),
}

/// Arguments of `brule experiment generate`.
#[derive(clap::Args, Debug)]
pub struct GenerateArgs {
    /// Master seed; the same seed gives byte-identical files.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Semantic family: `paper` (30 environments, as in the paper's table and the reference's
    /// actual output) or `both-p-no` (60, what the reference notebook meant).
    #[arg(long, value_enum, default_value = "paper")]
    pub semantic: SemanticVariant,
    /// Spatial cluster box: `centered` on the sampled centre (paper) or from its `corner`
    /// (reference code).
    #[arg(long, value_enum, default_value = "centered")]
    pub cluster_box: ClusterBox,
}

/// Runs an experiment subcommand.
pub fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Generate(a) => {
            let opts = GeneratorOptions {
                seed: a.seed,
                semantic: a.semantic,
                cluster_box: a.cluster_box,
            };
            let envs = generate::generate(&opts);
            generate::write(&a.out, &opts, &envs)
                .with_context(|| format!("writing environments to {}", a.out.display()))?;
            println!("wrote {} environments to {}", envs.len(), a.out.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}
