//! `brule experiment replan`: does replanning on observed presence help, measured as a user
//! would: paired runs with replanning off and on, the same seed and presence configuration in
//! both arms, on the shipped replanning maps, for BRULE and BRULE-E, at odometry drift x1 and
//! x5, with a perfect detector and one that misses 20 % of its detections.
//!
//! Per seed the statistic is `d = (true localisation error at the stop with replanning) -
//! (without)`: the quantity the planner minimises, unlike the distance to the goal, which the
//! 0.3 m arrival tolerance dominates. Each cell (map x planner x drift x miss rate) reports the
//! mean of `d` with its one-sided 95 % paired-bootstrap upper bound and whether it lies above 0
//! after Holm's correction over the cells; the cells of one drift are also pooled. Every
//! declaration is checked against the world (a tag declared present that is absent, or the
//! reverse, is wrong); path length and run time come from the simulator.
//!
//! Absence is physical (an absent tag is not in the world): the robot must find out from what
//! it sees, as on a real robot. Runs are in-process simulations, faster than real time, on up
//! to `threads` worker threads; each run is independent and seeded, so the table does not
//! depend on the thread count or the machine.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use tokio::sync::watch;

use crate::analysis::stats::{PairedDifference, paired_bootstrap};
use crate::map::Map;
use crate::planning::PlannerKind;
use crate::runtime::{Launch, RunOptions, RunSummary, RuntimeError, run_launch};
use crate::trial::{configuration_of_run, configurations};

/// One cell's condition.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// The launch config (its map is the cell's map).
    pub launch: PathBuf,
    /// The planner.
    pub planner: PlannerKind,
    /// Odometry drift of the world relative to the model.
    pub drift: f64,
    /// The simulated detector's miss rate.
    pub miss_rate: f64,
}

/// What the experiment runs.
#[derive(Clone, Debug)]
pub struct ReplanSpec {
    /// Launch configs, one per map.
    pub launches: Vec<PathBuf>,
    /// Planners.
    pub planners: Vec<PlannerKind>,
    /// Drift scales.
    pub drifts: Vec<f64>,
    /// Detector miss rates.
    pub miss_rates: Vec<f64>,
    /// Seeds per cell (split evenly over the map's presence configurations).
    pub seeds: usize,
    /// Worker threads.
    pub threads: usize,
}

impl ReplanSpec {
    /// The experiment: both replanning maps, BRULE and BRULE-E, drift x1 and x5, miss
    /// rate 0 and 0.2, `seeds` seeds.
    pub fn standard(root: &Path, seeds: usize, threads: usize) -> Self {
        Self {
            launches: vec![
                root.join("launch-configs/sim-killian.yaml"),
                root.join("launch-configs/sim-two-routes.yaml"),
            ],
            planners: vec![PlannerKind::Brule, PlannerKind::BruleE],
            drifts: vec![1.0, 5.0],
            miss_rates: vec![0.0, 0.2],
            seeds,
            threads,
        }
    }

    /// Every cell, in table order.
    pub fn cells(&self) -> Vec<Cell> {
        let mut out = Vec::new();
        for launch in &self.launches {
            for &planner in &self.planners {
                for &drift in &self.drifts {
                    for &miss_rate in &self.miss_rates {
                        out.push(Cell {
                            launch: launch.clone(),
                            planner,
                            drift,
                            miss_rate,
                        });
                    }
                }
            }
        }
        out
    }
}

/// One run's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRow {
    /// Index of the cell.
    pub cell: usize,
    /// Noise seed.
    pub seed: u64,
    /// Presence configuration label.
    pub configuration: String,
    /// Replanning on.
    pub replan: bool,
    /// Goal reached.
    pub reached: bool,
    /// |true - estimated position| at the stop, m.
    pub localisation_error_m: f64,
    /// |true position - goal| at the stop, m.
    pub goal_error_m: f64,
    /// Distance driven (the simulator's odometer), m.
    pub path_m: f64,
    /// Simulated motion time, s.
    pub time_s: f64,
    /// Declarations made.
    pub declarations: usize,
    /// Of those, wrong against the world.
    pub wrong_declarations: usize,
    /// Replans switched to.
    pub replans_adopted: u64,
    /// Replans declined as no better than carrying on.
    pub replans_declined: u64,
}

/// A cell's paired statistics.
#[derive(Clone, Debug)]
pub struct CellResult {
    /// The condition.
    pub cell: Cell,
    /// `d` over the seeds, m.
    pub difference: Option<PairedDifference>,
    /// Lies above 0 after Holm's correction over every cell (a significant harm).
    pub harm_after_holm: bool,
    /// Declarations and wrong ones with replanning on.
    pub declarations: usize,
    /// Wrong declarations.
    pub wrong: usize,
    /// Mean path length off and on, m.
    pub path_m: (f64, f64),
    /// Mean run time off and on, s.
    pub time_s: (f64, f64),
    /// Runs that did not reach the goal, off and on.
    pub failed: (usize, usize),
}

/// The experiment's outcome.
#[derive(Clone, Debug)]
pub struct ReplanReport {
    /// Every run.
    pub rows: Vec<RunRow>,
    /// Every cell.
    pub cells: Vec<CellResult>,
    /// Pooled over the cells of each drift: (drift, statistics).
    pub pooled: Vec<(f64, Option<PairedDifference>)>,
    /// Wall time, s.
    pub wall_s: f64,
    /// CPU time of this process, s (Linux; `None` elsewhere).
    pub cpu_s: Option<f64>,
}

/// The launch of one arm: replanning on or off, the world's drift scaled, the detector's miss
/// rate set.
fn arm_launch(cell: &Cell, replan: bool) -> Result<Launch, RuntimeError> {
    let mut launch = Launch::load(&cell.launch)?;
    let c = &mut launch.config;
    c.planner.replan_on_observation = replan;
    if let Some(sim) = c.sim.as_mut() {
        sim.physics.odometry = Some(sim.physics.odometry_noise().scaled(cell.drift));
        sim.detection.miss_rate = cell.miss_rate;
    }
    Ok(launch)
}

fn row_of(cell: usize, seed: u64, configuration: &str, replan: bool, s: &RunSummary) -> RunRow {
    let truth = s.truth.as_ref();
    let wrong = s
        .declarations
        .iter()
        .filter(|d| d.present != s.present_tags.contains(&d.tag_id))
        .count();
    RunRow {
        cell,
        seed,
        configuration: configuration.to_string(),
        replan,
        reached: s.reached,
        localisation_error_m: s.final_localisation_error_m.unwrap_or(f64::NAN),
        goal_error_m: s.final_error_true_m.unwrap_or(f64::NAN),
        path_m: truth.map_or(f64::NAN, |t| t.distance_m),
        time_s: truth.map_or(f64::NAN, |t| t.motion_time_s),
        declarations: s.declarations.len(),
        wrong_declarations: wrong,
        replans_adopted: s.counts.replans_adopted,
        replans_declined: s.counts.replans_declined,
    }
}

/// This process's user + system CPU time, s (from `/proc/self/stat`; `None` where there is no
/// such file).
fn process_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name (which is in parentheses and may hold spaces).
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    // USER_HZ is 100 on every Linux this runs on.
    Some((utime + stime) / 100.0)
}

/// Holm's step-down over `p` (one per cell): which hypotheses are rejected at `alpha`.
pub fn holm(p: &[f64], alpha: f64) -> Vec<bool> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut out = vec![false; m];
    for (k, &i) in order.iter().enumerate() {
        if p[i] <= alpha / (m - k) as f64 {
            out[i] = true;
        } else {
            break;
        }
    }
    out
}

/// Runs the experiment (see the module doc); `progress` is called after every run with
/// (done, total).
pub fn run_experiment(
    spec: &ReplanSpec,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ReplanReport, RuntimeError> {
    let t0 = std::time::Instant::now();
    let cpu0 = process_cpu_s();
    let cells = spec.cells();
    let mut jobs = Vec::new();
    for (ci, cell) in cells.iter().enumerate() {
        let map = Map::load(&Launch::load(&cell.launch)?.config.map)?;
        let configs = configurations(&map, spec.seeds, 0);
        for index in 0..spec.seeds {
            let Some(conf) = configs
                .get(configuration_of_run(index, spec.seeds, configs.len()))
                .cloned()
            else {
                continue;
            };
            for replan in [false, true] {
                jobs.push((ci, index as u64, conf.clone(), replan));
            }
        }
    }
    let total = jobs.len();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(spec.threads.max(1))
        .enable_all()
        .build()
        .map_err(RuntimeError::AsyncRuntime)?;
    let (_cancel_tx, cancel) = watch::channel(false);
    let rows: Vec<RunRow> = runtime.block_on(async {
        let mut rows = Vec::with_capacity(total);
        let mut set = tokio::task::JoinSet::new();
        let mut pending = jobs.into_iter();
        let mut failure = None;
        loop {
            while set.len() < spec.threads.max(1) {
                let Some((ci, seed, conf, replan)) = pending.next() else {
                    break;
                };
                let launch = match cells.get(ci).map(|c| arm_launch(c, replan)) {
                    Some(Ok(l)) => l,
                    Some(Err(e)) => return Err(e),
                    None => continue,
                };
                let options = RunOptions {
                    planner: cells.get(ci).map(|c| c.planner),
                    seed: Some(seed),
                    log: None,
                    realtime: Some(false),
                    present_ids: Some(conf.present_ids.clone()),
                    masked_ids: Some(Vec::new()),
                    run_id: None,
                    patrol_until_s: None,
                    vitals_csv: None,
                };
                let cancel = cancel.clone();
                set.spawn(async move {
                    let s = run_launch(launch, options, cancel, false).await;
                    s.map(|s| row_of(ci, seed, &conf.label, replan, &s))
                });
            }
            let Some(done) = set.join_next().await else {
                break;
            };
            match done {
                Ok(Ok(row)) => rows.push(row),
                Ok(Err(e)) => failure = failure.or(Some(e)),
                Err(e) => failure = failure.or(Some(RuntimeError::RunPanicked(e))),
            }
            progress(rows.len(), total);
        }
        match failure {
            Some(e) => Err(e),
            None => Ok(rows),
        }
    })?;
    let mut rows = rows;
    // Completion order depends on the machine; the report does not.
    rows.sort_by(|a, b| {
        (a.cell, a.seed, a.replan)
            .partial_cmp(&(b.cell, b.seed, b.replan))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    Ok(summarise(
        &cells,
        spec,
        rows,
        t0.elapsed().as_secs_f64(),
        cpu0.zip(process_cpu_s()).map(|(a, b)| b - a),
    ))
}

fn pairs(rows: &[RunRow], cell: usize) -> Vec<(&RunRow, &RunRow)> {
    let of = |replan: bool| {
        rows.iter()
            .filter(move |r| r.cell == cell && r.replan == replan)
    };
    of(false)
        .filter_map(|off| of(true).find(|on| on.seed == off.seed).map(|on| (off, on)))
        .collect()
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn summarise(
    cells: &[Cell],
    spec: &ReplanSpec,
    rows: Vec<RunRow>,
    wall_s: f64,
    cpu_s: Option<f64>,
) -> ReplanReport {
    let mut results: Vec<CellResult> = cells
        .iter()
        .enumerate()
        .map(|(ci, cell)| {
            let p = pairs(&rows, ci);
            let d: Vec<f64> = p
                .iter()
                .map(|(off, on)| on.localisation_error_m - off.localisation_error_m)
                .collect();
            CellResult {
                cell: cell.clone(),
                difference: paired_bootstrap(&d),
                harm_after_holm: false,
                declarations: p.iter().map(|(_, on)| on.declarations).sum(),
                wrong: p.iter().map(|(_, on)| on.wrong_declarations).sum(),
                path_m: (
                    mean(p.iter().map(|(off, _)| off.path_m)),
                    mean(p.iter().map(|(_, on)| on.path_m)),
                ),
                time_s: (
                    mean(p.iter().map(|(off, _)| off.time_s)),
                    mean(p.iter().map(|(_, on)| on.time_s)),
                ),
                failed: (
                    p.iter().filter(|(off, _)| !off.reached).count(),
                    p.iter().filter(|(_, on)| !on.reached).count(),
                ),
            }
        })
        .collect();
    let pvals: Vec<f64> = results
        .iter()
        .map(|r| r.difference.map_or(1.0, |d| d.p_not_above_zero))
        .collect();
    for (r, h) in results.iter_mut().zip(holm(&pvals, 0.05)) {
        r.harm_after_holm = h;
    }
    let pooled = spec
        .drifts
        .iter()
        .map(|&drift| {
            let d: Vec<f64> = cells
                .iter()
                .enumerate()
                .filter(|(_, c)| c.drift == drift)
                .flat_map(|(ci, _)| {
                    pairs(&rows, ci)
                        .into_iter()
                        .map(|(off, on)| on.localisation_error_m - off.localisation_error_m)
                        .collect::<Vec<_>>()
                })
                .collect();
            (drift, paired_bootstrap(&d))
        })
        .collect();
    ReplanReport {
        rows,
        cells: results,
        pooled,
        wall_s,
        cpu_s,
    }
}

impl ReplanReport {
    /// The Markdown table (for EXPERIMENTS.md).
    pub fn markdown(&self) -> String {
        let cm = |x: f64| format!("{:+.1}", 100.0 * x);
        let mut s = String::from(
            "| map | planner | drift | miss rate | pairs | mean d (cm) | one-sided 95 % upper (cm) | \
             above 0 after Holm | declarations (wrong) | path off / on (m) | time off / on (s) | \
             not reached off / on |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for r in &self.cells {
            let map = r
                .cell
                .launch
                .file_stem()
                .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
            let (n, m, u) = r.difference.map_or((0, "-".into(), "-".into()), |d| {
                (d.n, cm(d.mean), cm(d.upper_one_sided95))
            });
            let _ = writeln!(
                s,
                "| {map} | {} | x{} | {} | {n} | {m} | {u} | {} | {} ({}) | {:.1} / {:.1} | {:.0} / {:.0} | {} / {} |",
                r.cell.planner.name(),
                r.cell.drift,
                r.cell.miss_rate,
                if r.harm_after_holm { "**yes**" } else { "no" },
                r.declarations,
                r.wrong,
                r.path_m.0,
                r.path_m.1,
                r.time_s.0,
                r.time_s.1,
                r.failed.0,
                r.failed.1,
            );
        }
        for (drift, d) in &self.pooled {
            if let Some(d) = d {
                let _ = writeln!(
                    s,
                    "| pooled | all | x{drift} | all | {} | {} | {} | | | | | |",
                    d.n,
                    cm(d.mean),
                    cm(d.upper_one_sided95)
                );
            }
        }
        let declared: usize = self.cells.iter().map(|c| c.declarations).sum();
        let wrong: usize = self.cells.iter().map(|c| c.wrong).sum();
        let _ = writeln!(
            s,
            "\n{} runs; {declared} declarations, {wrong} wrong; wall {:.0} s{}.",
            self.rows.len(),
            self.wall_s,
            self.cpu_s
                .map(|c| format!(
                    ", CPU {c:.0} s ({:.2} s per run)",
                    c / self.rows.len().max(1) as f64
                ))
                .unwrap_or_default()
        );
        s
    }

    /// Every run as CSV.
    pub fn csv(&self, cells: &[Cell]) -> String {
        let mut s = String::from(
            "map,planner,drift,miss_rate,seed,configuration,replan,reached,localisation_error_m,goal_error_m,path_m,time_s,declarations,wrong_declarations,replans_adopted,replans_declined\n",
        );
        for r in &self.rows {
            let Some(c) = cells.get(r.cell) else { continue };
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{:.6},{:.6},{:.3},{:.2},{},{},{},{}",
                c.launch
                    .file_stem()
                    .map_or_else(String::new, |s| s.to_string_lossy().into_owned()),
                c.planner.name(),
                c.drift,
                c.miss_rate,
                r.seed,
                r.configuration,
                r.replan,
                r.reached,
                r.localisation_error_m,
                r.goal_error_m,
                r.path_m,
                r.time_s,
                r.declarations,
                r.wrong_declarations,
                r.replans_adopted,
                r.replans_declined
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holm_steps_down_and_stops_at_the_first_acceptance() {
        // m = 4: thresholds 0.0125, 0.0167, 0.025, 0.05 in p order.
        assert_eq!(
            holm(&[0.01, 0.04, 0.015, 0.5], 0.05),
            vec![true, false, true, false]
        );
        assert_eq!(holm(&[0.02, 0.02], 0.05), vec![true, true]);
        assert_eq!(holm(&[0.03, 0.02], 0.05), vec![true, true]);
        assert_eq!(holm(&[0.03, 0.04], 0.05), vec![false, false]);
    }
}
