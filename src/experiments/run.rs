//! Running the experiments: for every environment and trial (a start/goal pair), every
//! planner plans once; each plan is rolled out over the environment's M sampled evanescence
//! configurations, and compared with the privileged BRM that knows each configuration.
//!
//! In: an environment directory (`manifest.yaml` + maps, from [`super::generate`]) and a
//! [`RunConfig`] (tier). Out: `OUT/run.json` (the configuration, which shards and resumes must
//! share) and one CSV row per (trial, planner) in `OUT/results[-shard-I-of-N].csv`, appended
//! and flushed as soon as it is known. A restarted run reads its CSV and skips the rows it
//! already has; a torn last line (kill during a write) is cut off first.
//!
//! Regret, as in the paper's figure: the mean over the M configurations of
//! (probability mass of the plan) - (probability mass of the privileged plan), both from the
//! deterministic covariance rollout (`planning::PlanEvaluator`). 0 is oracle-level; it is
//! usually negative; positive values happen because the privileged search also prunes.

use std::collections::{BTreeSet, HashMap};
use std::fs::OpenOptions;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex as StdMutex};
use std::time::{Duration, Instant};

use nalgebra::Point2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use super::error::RunError;
use super::generate::{MANIFEST_FILE, Manifest, ManifestEntry};
pub use super::rows::{Row, read_rows};
use crate::belief::PlanningModels;
use crate::geometry;
use crate::lepd::LandmarkSet;
use crate::map::Map;
use crate::planning::{self, PlanEvaluator, PlanNode, PlanProblem, PlannerConfig, PlannerKind};

/// Seed of every BRULE / BRULE-E planner call (the reference's 12345).
pub const PLANNER_SEED: u64 = 12345;

/// One planner of the comparison: a [`PlannerKind`] with its size, or the privileged BRM
/// (which only the experiments run, one plan per configuration).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(tag = "planner", content = "size", rename_all = "snake_case")]
pub enum PlannerSpec {
    /// The BRM assuming every landmark present (plotted at size 1, as in the paper).
    Optimistic,
    /// BRULE with at most K components.
    Brule(usize),
    /// BRULE-E with N samples.
    BruleE(usize),
    /// The privileged BRM, one plan per evaluation configuration (regret 0 by definition:
    /// its row checks the bookkeeping).
    Privileged,
}

impl PlannerSpec {
    /// The planner column of the CSV.
    pub fn name(self) -> &'static str {
        match self {
            PlannerSpec::Optimistic => "optimistic",
            PlannerSpec::Brule(_) => "brule",
            PlannerSpec::BruleE(_) => "brule_e",
            PlannerSpec::Privileged => "privileged",
        }
    }

    /// The size column (K, N; 1 for the optimistic BRM, 0 for the privileged one).
    pub fn size(self) -> usize {
        match self {
            PlannerSpec::Optimistic => 1,
            PlannerSpec::Brule(k) | PlannerSpec::BruleE(k) => k,
            PlannerSpec::Privileged => 0,
        }
    }

    /// The planner call of this row ([`PlannerKind::config`] with the experiments' seed);
    /// `None` for the privileged BRM, which plans once per configuration.
    pub fn config(self) -> Option<PlannerConfig> {
        match self {
            PlannerSpec::Optimistic => Some(PlannerKind::BrmOptimistic.config(None, PLANNER_SEED)),
            PlannerSpec::Brule(k) => Some(PlannerKind::Brule.config(Some(k), PLANNER_SEED)),
            PlannerSpec::BruleE(n) => Some(PlannerKind::BruleE.config(Some(n), PLANNER_SEED)),
            PlannerSpec::Privileged => None,
        }
    }

    /// Parses the CSV's (planner, size) columns back.
    pub fn from_columns(name: &str, size: usize) -> Option<Self> {
        match name {
            "optimistic" => Some(PlannerSpec::Optimistic),
            "brule" => Some(PlannerSpec::Brule(size)),
            "brule_e" => Some(PlannerSpec::BruleE(size)),
            "privileged" => Some(PlannerSpec::Privileged),
            _ => None,
        }
    }
}

/// The named tiers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Tier {
    /// CI: a few small environments, one trial, few samples, every planner and size.
    Smoke,
    /// Every environment, few trials and samples (about an hour on 2 cores).
    Reduced,
    /// The paper: 200 trials, 1000 samples, 13,200 trials per planner.
    Paper,
}

/// What a run does. Shards and resumed runs must have equal configs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The tier it started from (overrides may have changed the numbers).
    pub tier: Tier,
    /// Start/goal pairs per environment.
    pub trials_per_env: usize,
    /// Evanescence configurations each plan is evaluated on (paper: 1000).
    pub eval_samples: usize,
    /// The planners, in CSV order.
    pub planners: Vec<PlannerSpec>,
    /// Per-planner-call timeout, seconds (paper: 3600).
    pub plan_timeout_s: f64,
    /// Only environments whose name contains one of these (empty: all).
    pub env_filter: Vec<String>,
    /// At most this many environments per family after filtering (None: all).
    pub max_envs_per_family: Option<usize>,
    /// Fingerprint of the environment directory (manifest and maps).
    pub envs_fingerprint: String,
    /// The selected environments, in manifest order (filled by [`run`]): `merge` checks that
    /// every (environment, trial, planner) has its row.
    #[serde(default)]
    pub environments: Vec<String>,
}

/// The planners of the paper: optimistic, BRULE and BRULE-E at each size, plus privileged.
pub fn paper_planners(sizes: &[usize]) -> Vec<PlannerSpec> {
    let mut v = vec![PlannerSpec::Optimistic];
    v.extend(sizes.iter().map(|&k| PlannerSpec::Brule(k)));
    v.extend(sizes.iter().map(|&n| PlannerSpec::BruleE(n)));
    v.push(PlannerSpec::Privileged);
    v
}

/// The paper's sizes K = N.
pub const PAPER_SIZES: [usize; 4] = [1, 10, 100, 1000];

impl RunConfig {
    /// The tier's defaults (fingerprint empty until [`RunConfig::with_envs`]).
    pub fn tier(tier: Tier) -> Self {
        let (trials, samples, timeout, filter, per_family) = match tier {
            // One small environment per family (10 landmarks; spatial: 5 clusters, 50).
            Tier::Smoke => (
                1,
                10,
                600.0,
                vec!["density0.001".to_string(), "clusters0.0005".to_string()],
                Some(1),
            ),
            Tier::Reduced => (2, 50, 600.0, vec![], None),
            Tier::Paper => (200, 1000, 3600.0, vec![], None),
        };
        Self {
            tier,
            trials_per_env: trials,
            eval_samples: samples,
            planners: paper_planners(&PAPER_SIZES),
            plan_timeout_s: timeout,
            env_filter: filter,
            max_envs_per_family: per_family,
            envs_fingerprint: String::new(),
            environments: Vec::new(),
        }
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A deterministic slice of the work: units with `index % count == index_of_shard`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole run.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N`.
    pub fn parse(text: &str) -> Result<Self, RunError> {
        let bad = || RunError::BadShard(text.to_string());
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// The results file of this shard.
    pub fn file_name(self) -> String {
        if self.count == 1 {
            "results.csv".to_string()
        } else {
            format!("results-shard-{}-of-{}.csv", self.index, self.count)
        }
    }
}

/// At most this many presence patterns are enumerated for a row's `exact_size`.
pub const EXACT_PATTERN_LIMIT: usize = 256;

/// FNV-1a, 64 bit: a stable fingerprint (not for security).
fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// A loaded environment.
pub struct LoadedEnv {
    /// Its manifest entry.
    pub entry: ManifestEntry,
    /// Its map.
    pub map: Map,
    /// The M evaluation configurations (present LEPD members), from its evaluation seed.
    pub configs: Vec<LandmarkSet>,
}

/// Loads the manifest and the selected environments; returns them with the fingerprint.
pub fn load_envs(
    envs_dir: &Path,
    config: &RunConfig,
) -> Result<(Vec<LoadedEnv>, String), RunError> {
    let manifest = Manifest::load(envs_dir)?;
    let manifest_path = envs_dir.join(MANIFEST_FILE);
    let mut h = fnv1a(
        &std::fs::read(&manifest_path).map_err(io(&manifest_path))?,
        0xcbf2_9ce4_8422_2325,
    );
    let mut per_family: HashMap<_, usize> = HashMap::new();
    let mut out = Vec::new();
    for entry in manifest.environments {
        if !config.env_filter.is_empty()
            && !config
                .env_filter
                .iter()
                .any(|f| entry.name.contains(f.as_str()))
        {
            continue;
        }
        let n = per_family.entry(entry.family).or_insert(0);
        if config.max_envs_per_family.is_some_and(|m| *n >= m) {
            continue;
        }
        *n += 1;
        let path = envs_dir.join(&entry.map);
        h = fnv1a(&std::fs::read(&path).map_err(io(&path))?, h);
        let map = Map::load(&path)?;
        let lepd = map.lepd();
        let mut rng = ChaCha8Rng::seed_from_u64(entry.evaluation_seed);
        let configs = (0..config.eval_samples)
            .map(|_| lepd.sample(&mut rng))
            .collect();
        out.push(LoadedEnv {
            entry,
            map,
            configs,
        });
    }
    if out.is_empty() {
        return Err(RunError::NoEnvironments(config.env_filter.clone()));
    }
    Ok((out, format!("{h:016x}")))
}

/// The start and goal of trial `trial`: uniform in the roadmap's bounding box, drawn in
/// sequence from the environment's start/goal seed (trial t is the same whatever the count).
pub fn trial_points(map: &Map, start_goal_seed: u64, trial: usize) -> (Point2<f64>, Point2<f64>) {
    let nodes = map.roadmap().nodes();
    let (mut x0, mut x1, mut y0, mut y1) = (0.0, 0.0, 0.0, 0.0);
    if let Some(p) = nodes.first() {
        (x0, x1, y0, y1) = (p.x, p.x, p.y, p.y);
    }
    for p in nodes {
        x0 = f64::min(x0, p.x);
        x1 = f64::max(x1, p.x);
        y0 = f64::min(y0, p.y);
        y1 = f64::max(y1, p.y);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(start_goal_seed);
    let mut draw = || {
        Point2::new(
            x0 + (x1 - x0) * rng.random::<f64>(),
            y0 + (y1 - y0) * rng.random::<f64>(),
        )
    };
    let mut pair = (draw(), draw());
    for _ in 0..trial {
        pair = (draw(), draw());
    }
    pair
}

fn plan_string(nodes: &[PlanNode]) -> String {
    nodes
        .iter()
        .map(|n| match n {
            PlanNode::Start => "S".to_string(),
            PlanNode::Goal => "G".to_string(),
            PlanNode::Node(i) => i.to_string(),
        })
        .collect::<Vec<_>>()
        .join(" ")
}

fn status_of(e: &planning::PlanningError) -> String {
    match e {
        planning::PlanningError::Timeout => "timeout".to_string(),
        planning::PlanningError::Unreachable => "unreachable".to_string(),
        other => format!("error: {other}").replace([',', '\n'], ";"),
    }
}

/// Runs every planner in `todo` on trial `trial` of `env`, handing each row to `emit` as
/// soon as it is known (the privileged plans are computed first, once per distinct
/// configuration). Stops at the first error of `emit`.
pub fn run_trial(
    env: &LoadedEnv,
    trial: usize,
    config: &RunConfig,
    todo: &[PlannerSpec],
    emit: &mut dyn FnMut(Row) -> Result<(), RunError>,
) -> Result<(), RunError> {
    let map = &env.map;
    let (start, goal) = trial_points(map, env.entry.start_goal_seed, trial);
    let start_cov_in_robot = PlanningModels::default().initial_covariance();
    // A timeout too large for a Duration (or not positive) means no limit, not a panic.
    let problem = PlanProblem::on_map(
        map,
        geometry::pose(start.x, start.y, 0.0),
        start_cov_in_robot,
        goal,
    )
    .with_timeout(Duration::try_from_secs_f64(config.plan_timeout_s).ok());
    let row = |spec: PlannerSpec,
               status: String,
               time: f64,
               size: f64,
               regret: f64,
               n: usize,
               plan: String| Row {
        env: env.entry.name.clone(),
        family: env.entry.family.as_str().to_string(),
        trial,
        planner: spec.name().to_string(),
        size: spec.size(),
        status,
        timed_out: false,
        plan_time_s: time,
        expected_size: size,
        expected_size_se: f64::NAN,
        exact_size: f64::NAN,
        planner_size: f64::NAN,
        regret,
        eval_samples: n,
        plan,
        start_x_m: start.x,
        start_y_m: start.y,
        goal_x_m: goal.x,
        goal_y_m: goal.y,
    };
    let mut evaluator = match PlanEvaluator::new(&problem) {
        Ok(e) => e,
        Err(e) => {
            for &s in todo {
                emit(row(
                    s,
                    status_of(&e),
                    0.0,
                    f64::NAN,
                    f64::NAN,
                    0,
                    String::new(),
                ))?;
            }
            return Ok(());
        }
    };
    // The privileged BRM once per distinct configuration: its size there, and its time.
    type Oracle = Option<(Vec<PlanNode>, f64)>;
    let mut oracle: HashMap<LandmarkSet, Oracle> = HashMap::new();
    let mut oracle_time = 0.0;
    let mut oracle_calls = 0usize;
    let mut oracle_timed_out = false;
    for c in &env.configs {
        if oracle.contains_key(c) {
            continue;
        }
        let t0 = Instant::now();
        let result = planning::plan(
            &problem,
            &PlannerConfig::PrivilegedBrm { present: c.clone() },
        );
        oracle_time += t0.elapsed().as_secs_f64();
        oracle_calls += 1;
        oracle_timed_out |= result.as_ref().is_ok_and(|p| p.stats.timed_out);
        let found = result.ok().and_then(|p| {
            let size = evaluator.size(&p.nodes, c).ok().filter(|s| s.is_finite())?;
            Some((p.nodes, size))
        });
        oracle.insert(c.clone(), found);
    }
    // Configurations (with multiplicity) where the privileged plan exists.
    let usable: Vec<(&LandmarkSet, &[PlanNode], f64)> = env
        .configs
        .iter()
        .filter_map(|c| match oracle.get(c) {
            Some(Some((nodes, size))) => Some((c, nodes.as_slice(), *size)),
            _ => None,
        })
        .collect();
    for &spec in todo {
        let kind = match spec.config() {
            Some(kind) => kind,
            None => {
                let n = usable.len().max(1) as f64;
                let sizes: Vec<f64> = usable.iter().map(|(_, _, s)| *s).collect();
                let (mean_size, mean_se) = planning::mean_and_standard_error(&sizes);
                // Regret of each privileged plan against itself, rolled out again like the
                // other planners' plans: 0 unless the evaluation or the bookkeeping is off.
                let mut regret = 0.0;
                for (c, nodes, oracle_size) in &usable {
                    let again = evaluator.size(nodes, c).unwrap_or(f64::NAN);
                    // mass difference (1 - again) - (1 - oracle) without forming 1 - size
                    regret += oracle_size - again;
                }
                let regret = regret / n;
                let mut r = row(
                    spec,
                    "ok".to_string(),
                    oracle_time / oracle_calls.max(1) as f64,
                    mean_size,
                    regret,
                    usable.len(),
                    String::new(),
                );
                r.expected_size_se = mean_se;
                r.timed_out = oracle_timed_out;
                emit(r)?;
                continue;
            }
        };
        let t0 = Instant::now();
        let result = planning::plan(&problem, &kind);
        let time = t0.elapsed().as_secs_f64();
        match result {
            Ok(plan) => {
                let mut sizes = Vec::with_capacity(usable.len());
                let mut sum_regret = 0.0;
                let mut n = 0usize;
                let mut failed = None;
                for (c, _, oracle_size) in &usable {
                    match evaluator.size(&plan.nodes, c) {
                        Ok(s) => {
                            sizes.push(s);
                            // (1 - s) - (1 - oracle) without forming 1 - size
                            sum_regret += oracle_size - s;
                            n += 1;
                        }
                        Err(e) => {
                            failed = Some(status_of(&e));
                            break;
                        }
                    }
                }
                let nf = n.max(1) as f64;
                let (mean_size, mean_se) = planning::mean_and_standard_error(&sizes);
                let exact = planning::exact_expected_size(
                    &problem,
                    &mut evaluator,
                    &plan.nodes,
                    EXACT_PATTERN_LIMIT,
                )
                .ok()
                .flatten();
                let mut r = row(
                    spec,
                    failed.unwrap_or_else(|| "ok".to_string()),
                    time,
                    if n == 0 { f64::NAN } else { mean_size },
                    sum_regret / nf,
                    n,
                    plan_string(&plan.nodes),
                );
                r.expected_size_se = mean_se;
                r.exact_size = exact.map_or(f64::NAN, |e| e.expected_size);
                r.planner_size = plan.final_size;
                r.timed_out = plan.stats.timed_out;
                emit(r)?;
            }
            Err(e) => emit(row(
                spec,
                status_of(&e),
                time,
                f64::NAN,
                f64::NAN,
                0,
                String::new(),
            ))?,
        }
    }
    Ok(())
}

/// The run's configuration file.
pub const RUN_CONFIG_FILE: &str = "run.json";

/// Writes `out/run.json`, or checks that an existing one is equal.
pub fn check_or_write_config(out: &Path, config: &RunConfig) -> Result<(), RunError> {
    let path = out.join(RUN_CONFIG_FILE);
    let new = serde_json::to_string_pretty(config).map_err(|e| RunError::Csv {
        path: path.clone(),
        message: e.to_string(),
    })?;
    match std::fs::read_to_string(&path) {
        Ok(existing) => {
            let parsed: Result<RunConfig, _> = serde_json::from_str(&existing);
            if parsed.as_ref().ok() != Some(config) {
                return Err(RunError::ConfigMismatch {
                    path,
                    existing: existing.split_whitespace().collect::<Vec<_>>().join(" "),
                    new: new.split_whitespace().collect::<Vec<_>>().join(" "),
                });
            }
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // Written to a private file and hard-linked into place: the link either creates
            // the complete file or fails because another task got there first, in which case
            // that task's file is checked like any existing one. Nobody reads a partial file.
            let tmp = out.join(format!(
                ".{RUN_CONFIG_FILE}.{}.{}.tmp",
                std::process::id(),
                fnv1a(format!("{:?}", std::thread::current().id()).as_bytes(), 1)
            ));
            std::fs::write(&tmp, new + "\n").map_err(io(&tmp))?;
            let linked = std::fs::hard_link(&tmp, &path);
            let _ = std::fs::remove_file(&tmp);
            match linked {
                Ok(()) => Ok(()),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    check_or_write_config(out, config)
                }
                Err(e) => Err(io(&path)(e)),
            }
        }
        Err(e) => Err(io(&path)(e)),
    }
}

/// Writes `text` to `path` atomically: a temporary file in the same directory, renamed over.
pub fn write_atomically(path: &Path, text: &[u8]) -> Result<(), RunError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().to_string());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, text).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// Summary of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Rows written by this invocation.
    pub rows_written: usize,
    /// Rows found from earlier invocations and skipped.
    pub rows_skipped: usize,
    /// The results file.
    pub results: PathBuf,
    /// Wall time, seconds.
    pub elapsed_s: f64,
}

/// Progress of a run, reported after every finished work unit (an environment's trial).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Units finished by this invocation.
    pub done: usize,
    /// Units this invocation has to do.
    pub total: usize,
}

/// A progress callback that ignores its reports.
pub fn no_progress(_: Progress) {}

/// Runs (or resumes) `shard` of the experiment described by `config` on `envs_dir` into
/// `out`, calling `progress` (from worker threads) as units finish.
pub fn run(
    envs_dir: &Path,
    out: &Path,
    mut config: RunConfig,
    shard: Shard,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<RunSummary, RunError> {
    let t0 = Instant::now();
    let (envs, fingerprint) = load_envs(envs_dir, &config)?;
    config.envs_fingerprint = fingerprint;
    config.environments = envs.iter().map(|e| e.entry.name.clone()).collect();
    std::fs::create_dir_all(out).map_err(io(out))?;
    check_or_write_config(out, &config)?;
    let results = out.join(shard.file_name());
    let existing = read_rows(&results, true)?;
    let done: BTreeSet<_> = existing.iter().map(Row::key).collect();
    // Work units: (environment, trial), this shard's slice, with the planners still to do.
    let mut units = Vec::new();
    let mut skipped = 0;
    let mut index = 0usize;
    for (ei, env) in envs.iter().enumerate() {
        for trial in 0..config.trials_per_env {
            let mine = index % shard.count == shard.index;
            index += 1;
            if !mine {
                continue;
            }
            let todo: Vec<PlannerSpec> = config
                .planners
                .iter()
                .copied()
                .filter(|p| {
                    let key = (
                        env.entry.name.clone(),
                        trial,
                        p.name().to_string(),
                        p.size(),
                    );
                    !done.contains(&key)
                })
                .collect();
            skipped += config.planners.len() - todo.len();
            if !todo.is_empty() {
                units.push((ei, trial, todo));
            }
        }
    }
    let fresh = existing.is_empty()
        && std::fs::metadata(&results)
            .map(|m| m.len() == 0)
            .unwrap_or(true);
    let file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&results)
        .map_err(io(&results))?;
    let writer = Arc::new(StdMutex::new((file, fresh)));
    let total = units.len();
    let finished = std::sync::atomic::AtomicUsize::new(0);
    let written = StdMutex::new(0usize);
    let failure: StdMutex<Option<RunError>> = StdMutex::new(None);
    units.par_iter().for_each(|(ei, trial, todo)| {
        let Some(env) = envs.get(*ei) else { return };
        if failure.lock().map(|f| f.is_some()).unwrap_or(true) {
            return;
        }
        let mut emit = |r: Row| -> Result<(), RunError> {
            append_row(&writer, &results, &r)?;
            if let Ok(mut w) = written.lock() {
                *w += 1;
            }
            Ok(())
        };
        if let Err(e) = run_trial(env, *trial, &config, todo, &mut emit)
            && let Ok(mut f) = failure.lock()
        {
            f.get_or_insert(e);
        }
        let done = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress(Progress { done, total });
    });
    if let Some(e) = failure.into_inner().ok().flatten() {
        return Err(e);
    }
    Ok(RunSummary {
        rows_written: written.into_inner().unwrap_or(0),
        rows_skipped: skipped,
        results,
        elapsed_s: t0.elapsed().as_secs_f64(),
    })
}

/// Serialises one row (with the header first if the file is new) and writes it with a
/// single `write_all` + flush, so a kill leaves at most one torn last line.
fn append_row(
    writer: &StdMutex<(std::fs::File, bool)>,
    path: &Path,
    row: &Row,
) -> Result<(), RunError> {
    let csv_err = |e: &dyn std::fmt::Display| RunError::Csv {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut guard = writer.lock().map_err(|e| csv_err(&e))?;
    let (file, needs_header) = &mut *guard;
    let mut w = csv::WriterBuilder::new()
        .has_headers(*needs_header)
        .from_writer(Vec::new());
    w.serialize(row).map_err(|e| csv_err(&e))?;
    let bytes = w.into_inner().map_err(|e| csv_err(&e))?;
    file.write_all(&bytes).map_err(io(path))?;
    file.flush().map_err(io(path))?;
    *needs_header = false;
    Ok(())
}
