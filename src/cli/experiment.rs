//! `brule experiment ...`: the paper's simulation experiments.
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use crate::experiments::generate::{self, ClusterBox, GeneratorOptions, SemanticVariant};
use crate::experiments::run::{self, PlannerSpec, RunConfig, Shard, Tier};
use crate::experiments::{merge, report};

/// The experiment subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Generate the paper's 66 environments (map files + manifest.yaml) into a directory.
    Generate(GenerateArgs),
    /// Run (or resume) the planners on the environments' trials; one CSV row per trial and planner.
    Run(RunArgs),
    /// Join shard outputs into one results.csv (refuses mismatched run configurations).
    Merge(MergeArgs),
    /// Box plots of regret and planning time against planner size, and the Markdown table.
    Report(ReportArgs),
    /// Replanning on observed presence, off against on: paired seeded runs of the simulated
    /// robot on both replanning maps, BRULE and BRULE-E, drift x1 and x5, detector miss rate 0
    /// and 0.2; writes replan.md and replan.csv.
    Replan(ReplanArgs),
}

/// Arguments of `brule experiment replan`.
#[derive(clap::Args, Debug)]
pub struct ReplanArgs {
    /// Output directory (replan.md, replan.csv).
    #[arg(long)]
    pub out: PathBuf,
    /// Seeds per cell (split over each map's presence configurations). At least 2.
    #[arg(long, default_value_t = 30)]
    pub seeds: usize,
    /// Runs at once (default: the machine's cores; at most
    /// [`crate::config::max_worker_threads`], 4 per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Repository root holding launch-configs/ (default: the current directory).
    #[arg(long, default_value = ".")]
    pub root: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Arguments of `brule experiment run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Tier: smoke (CI, minutes), reduced (all 66 environments, about an hour on 2 cores) or
    /// paper (200 trials x 1000 samples).
    #[arg(long, value_enum, default_value = "smoke")]
    pub tier: Tier,
    /// Environment directory from `brule experiment generate` (default: OUT/envs, generated
    /// with --seed if missing).
    #[arg(long)]
    pub envs: Option<PathBuf>,
    /// Seed for generating OUT/envs when --envs is not given.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory: run.json and results[-shard-I-of-N].csv. Re-running resumes.
    #[arg(long)]
    pub out: PathBuf,
    /// Run only slice I of N (0 <= I < N) of the (environment, trial) units.
    #[arg(long)]
    pub shard: Option<String>,
    /// Override the tier's trials per environment.
    #[arg(long)]
    pub trials: Option<usize>,
    /// Override the tier's evaluation configurations per plan.
    #[arg(long)]
    pub eval_samples: Option<usize>,
    /// Override the planner sizes (K = N), comma separated, e.g. `1,10`.
    #[arg(long, value_delimiter = ',')]
    pub sizes: Option<Vec<usize>>,
    /// Only environments whose name contains one of these (comma separated).
    #[arg(long, value_delimiter = ',')]
    pub only: Option<Vec<String>>,
    /// Override the tier's limit of environments per family (0: no limit).
    #[arg(long)]
    pub max_envs_per_family: Option<usize>,
    /// Override the per-plan timeout, seconds: in (0, 86400], the range of a launch's
    /// `planner.timeout_s`.
    #[arg(long)]
    pub plan_timeout_s: Option<f64>,
    /// Worker threads (default: all cores; at most [`crate::config::max_worker_threads`],
    /// 4 per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Arguments of `brule experiment merge`.
#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// Directories holding run.json and results*.csv (one or more).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output directory for the merged run.json and results.csv.
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `brule experiment report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// A results.csv (merged or unsharded), or a directory whose results*.csv are all read.
    #[arg(long = "in")]
    pub input: PathBuf,
    /// Output directory for the SVG figures and report.md.
    #[arg(long)]
    pub out: PathBuf,
}

/// Upper bound of `--eval-samples` (the configurations of every environment are kept in
/// memory; the paper uses 1000).
pub const MAX_EVAL_SAMPLES: usize = 1_000_000;

/// Upper bound of `--trials` (trial t's start and goal are the t-th draws of a sequence, and
/// every unit is listed up front; the paper uses 200).
pub const MAX_TRIALS: usize = 10_000;

/// Upper bound of each `--sizes` entry (K components for BRULE, N samples and N inner searches
/// for BRULE-E; the paper's largest is 1000).
pub const MAX_PLANNER_SIZE: usize = 100_000;

/// Upper bound of the number of `--sizes` entries.
pub const MAX_SIZES: usize = 32;

/// The run configuration from a tier and the command-line overrides.
pub fn run_config(a: &RunArgs) -> anyhow::Result<RunConfig> {
    let mut c = RunConfig::tier(a.tier);
    if let Some(t) = a.trials {
        anyhow::ensure!(
            (1..=MAX_TRIALS).contains(&t),
            "--trials must be in 1..={MAX_TRIALS}, got {t}"
        );
        c.trials_per_env = t;
    }
    if let Some(m) = a.eval_samples {
        anyhow::ensure!(
            (1..=MAX_EVAL_SAMPLES).contains(&m),
            "--eval-samples must be in 1..={MAX_EVAL_SAMPLES} (every configuration is held in memory), got {m}"
        );
        c.eval_samples = m;
    }
    if let Some(sizes) = &a.sizes {
        anyhow::ensure!(
            !sizes.is_empty() && sizes.len() <= MAX_SIZES,
            "--sizes must list 1 to {MAX_SIZES} sizes, got {}",
            sizes.len()
        );
        if let Some(bad) = sizes
            .iter()
            .find(|&&k| !(1..=MAX_PLANNER_SIZE).contains(&k))
        {
            anyhow::bail!("--sizes: each size must be in 1..={MAX_PLANNER_SIZE}, got {bad}");
        }
        let mut sorted = sizes.clone();
        sorted.sort_unstable();
        sorted.dedup();
        anyhow::ensure!(
            sorted.len() == sizes.len(),
            "--sizes lists a size twice: {sizes:?}"
        );
        c.planners = run::paper_planners(sizes);
    }
    if let Some(only) = &a.only {
        c.env_filter = only.clone();
    }
    if let Some(m) = a.max_envs_per_family {
        c.max_envs_per_family = (m > 0).then_some(m);
    }
    if let Some(t) = a.plan_timeout_s {
        // The range of `planner.timeout_s`, which this flag is the experiment's version of.
        crate::config::seconds_arg("--plan-timeout-s", t).map_err(anyhow::Error::msg)?;
        c.plan_timeout_s = t;
    }
    crate::config::worker_threads_arg("--threads", a.threads).map_err(anyhow::Error::msg)?;
    debug_assert!(c.planners.contains(&PlannerSpec::Privileged));
    Ok(c)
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
        Command::Replan(a) => replan(a),
        Command::Generate(a) => {
            let opts = GeneratorOptions {
                seed: a.seed,
                semantic: a.semantic,
                cluster_box: a.cluster_box,
            };
            let envs = generate::generate(&opts);
            generate::write(&a.out, &opts, &envs)
                .with_context(|| format!("writing environments to {}", a.out.display()))?;
            super::write_stdout(&format!(
                "wrote {} environments to {}\n",
                envs.len(),
                a.out.display()
            ))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(a) => {
            let config = run_config(&a)?;
            let shard = match &a.shard {
                Some(s) => Shard::parse(s)?,
                None => Shard::ALL,
            };
            let envs = match &a.envs {
                Some(dir) => dir.clone(),
                None => {
                    let dir = a.out.join("envs");
                    if !dir.join(generate::MANIFEST_FILE).exists() {
                        let opts = GeneratorOptions::paper(a.seed);
                        generate::write(&dir, &opts, &generate::generate(&opts))
                            .with_context(|| format!("generating {}", dir.display()))?;
                    }
                    dir
                }
            };
            let threads = crate::config::worker_threads_arg("--threads", a.threads)
                .map_err(anyhow::Error::msg)?;
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .context("starting the worker threads")?;
            let bar = if a.quiet {
                indicatif::ProgressBar::hidden()
            } else {
                indicatif::ProgressBar::new(0)
            };
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {pos}/{len} trials, ETA {eta} {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            let progress = |p: run::Progress| {
                bar.set_length(p.total as u64);
                bar.set_position(p.done as u64);
            };
            let summary = pool.install(|| run::run(&envs, &a.out, config, shard, &progress));
            bar.finish_and_clear();
            let summary = summary?;
            super::write_stdout(&format!(
                "{}: wrote {} rows, skipped {} already done, {:.1} s\n",
                summary.results.display(),
                summary.rows_written,
                summary.rows_skipped,
                summary.elapsed_s
            ))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Merge(a) => {
            let s = merge::merge(&a.inputs, &a.out)?;
            super::write_stdout(&format!(
                "merged {} files into {}: {} rows ({} duplicate rows dropped)\n",
                s.files.len(),
                a.out.join("results.csv").display(),
                s.rows,
                s.duplicates
            ))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Report(a) => {
            let files = if a.input.is_dir() {
                merge::result_files(&a.input)?
            } else {
                vec![a.input.clone()]
            };
            let rows = crate::experiments::rows::read_all(&files)?;
            anyhow::ensure!(!rows.is_empty(), "no result rows in {}", a.input.display());
            let written = report::write_report(&rows, &a.out)?;
            super::write_stdout(&format!(
                "wrote {} files to {}\n",
                written.len(),
                a.out.display()
            ))?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `brule experiment replan`.
fn replan(a: ReplanArgs) -> anyhow::Result<ExitCode> {
    use crate::experiments::replan::{ReplanSpec, run_experiment};
    let threads =
        crate::config::worker_threads_arg("--threads", a.threads).map_err(anyhow::Error::msg)?;
    if a.seeds < 2 {
        anyhow::bail!(
            "--seeds must be at least 2 (a paired interval needs two pairs), got {}",
            a.seeds
        );
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let spec = ReplanSpec::standard(&a.root, a.seeds, threads);
    let cells = spec.cells();
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    let report = run_experiment(&spec, &mut |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    let md = report.markdown();
    std::fs::write(a.out.join("replan.md"), &md)
        .with_context(|| format!("writing {}", a.out.join("replan.md").display()))?;
    std::fs::write(a.out.join("replan.csv"), report.csv(&cells))
        .with_context(|| format!("writing {}", a.out.join("replan.csv").display()))?;
    super::write_stdout(&md)?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args() -> RunArgs {
        RunArgs {
            tier: Tier::Smoke,
            envs: None,
            seed: 0,
            out: PathBuf::from("out"),
            shard: None,
            trials: None,
            eval_samples: None,
            sizes: None,
            only: None,
            max_envs_per_family: None,
            plan_timeout_s: None,
            threads: None,
            quiet: true,
        }
    }

    /// `--plan-timeout-s` has the range of `planner.timeout_s` (a day at most) and
    /// `--threads` the machine's cap, each refused naming the flag before any work starts.
    #[test]
    fn plan_timeout_and_threads_are_refused_by_flag() {
        let ok = RunArgs {
            plan_timeout_s: Some(86_400.0),
            threads: Some(crate::config::max_worker_threads()),
            ..args()
        };
        assert_eq!(run_config(&ok).unwrap().plan_timeout_s, 86_400.0);
        for (flag, a) in [
            (
                "--plan-timeout-s",
                RunArgs {
                    plan_timeout_s: Some(1e308),
                    ..args()
                },
            ),
            (
                "--plan-timeout-s",
                RunArgs {
                    plan_timeout_s: Some(86_401.0),
                    ..args()
                },
            ),
            (
                "--plan-timeout-s",
                RunArgs {
                    plan_timeout_s: Some(0.0),
                    ..args()
                },
            ),
            (
                "--threads",
                RunArgs {
                    threads: Some(10_000),
                    ..args()
                },
            ),
            (
                "--threads",
                RunArgs {
                    threads: Some(0),
                    ..args()
                },
            ),
        ] {
            let e = run_config(&a).unwrap_err().to_string();
            assert!(e.contains(flag), "{flag}: {e}");
        }
    }
}
