//! Writing the analysis: Markdown and CSV tables, JSON with the raw arrays and stamps, TUM
//! trajectories, and the plots (through [`super::plots`]).
//!
//! Layout of the output directory:
//! - `summary.md`: per-planner and per-run tables (cross-track mean, std, RMSE, max, p95; goal
//!   error; time; NEES against the reference and, in simulation, the truth), the table the paper
//!   reports, then APE and RPE of the online estimate (evo's statistics) against the re-estimate
//!   and the truth.
//! - `runs.csv`, `planners.csv`: the same numbers, one row per run / planner.
//! - `analysis.json`: every run's raw arrays (arc length, cross-track error, sample positions)
//!   and trajectories with stamps, plus the planner aggregates and their bands.
//! - `tum/<run>.online.tum`, `tum/<run>.reference.tum`, `tum/<run>.truth.tum` (when logged):
//!   `timestamp tx ty tz qx qy qz qw`, seconds and metres, for `evo_ape tum a.tum b.tum`.
//! - `trajectories`, `cross_track`, `goal_error`, `nees`, each `.svg` and `.png`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::pose_error::{NeesSeries, PoseError, PoseErrorStats};
use super::{AnalysisError, PlannerSummary, RunAnalysis, TrajectoryPoint};
use crate::runlog::LandmarkInfo;

/// What [`write_report`] wrote.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReportFiles {
    /// Every file written.
    pub files: Vec<PathBuf>,
}

fn out_err(path: &Path, e: impl std::fmt::Display) -> AnalysisError {
    AnalysisError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn write_file(path: &Path, text: &str, files: &mut ReportFiles) -> Result<(), AnalysisError> {
    std::fs::write(path, text).map_err(|e| out_err(path, e))?;
    files.files.push(path.to_path_buf());
    Ok(())
}

/// A file-name-safe form of a run id.
pub fn file_stem(run_id: &str) -> String {
    let s: String = run_id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() { "run".into() } else { s }
}

/// TUM trajectory text: one line `t x y z qx qy qz qw` per pose (z = 0, yaw-only quaternion).
pub fn tum_text(trajectory: &[TrajectoryPoint]) -> String {
    let mut out = String::with_capacity(trajectory.len() * 80);
    for p in trajectory {
        let t = p.map_from_robot.translation.vector;
        let half = p.map_from_robot.rotation.angle() * 0.5;
        let _ = writeln!(
            out,
            "{:.9} {:.6} {:.6} 0 0 0 {:.9} {:.9}",
            p.stamp.as_secs_f64(),
            t.x,
            t.y,
            half.sin(),
            half.cos()
        );
    }
    out
}

fn cm(x: f64) -> String {
    if x.is_finite() {
        format!("{:.1}", x * 100.0)
    } else {
        "-".into()
    }
}

fn opt_cm(x: Option<f64>) -> String {
    x.map_or_else(|| "-".into(), cm)
}

/// The Markdown summary (centimetres, like the paper).
pub fn markdown(runs: &[RunAnalysis], planners: &[PlannerSummary]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Per planner\n");
    let _ = writeln!(
        s,
        "| planner | runs | goal error mean ± std (cm) | true goal error mean ± std (cm) | cross-track mean (cm) | std | RMSE | max abs | p95 abs | time (s) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for p in planners {
        let ct = p.cross_track.unwrap_or_default();
        let truth = match (p.goal_error_true_mean_m, p.goal_error_true_std_m) {
            (Some(m), Some(sd)) => format!("{} ± {}", cm(m), cm(sd)),
            _ => "-".into(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} ± {} | {} | {} | {} | {} | {} | {} | {:.1} |",
            p.planner,
            p.runs,
            cm(p.goal_error_mean_m),
            cm(p.goal_error_std_m),
            truth,
            cm(ct.mean),
            cm(ct.std),
            cm(ct.rmse),
            cm(ct.max_abs),
            cm(ct.p95_abs),
            p.duration_mean_s
        );
    }
    let _ = writeln!(s, "\n## Per run\n");
    let _ = writeln!(
        s,
        "| run | planner | world | plans followed | samples | cross-track mean (cm) | std | RMSE | max abs | p95 abs | goal error (cm) | true goal error (cm) | online goal error (cm) | time (s) | detections (masked / used offline) | NEES online vs ref | NEES online vs truth | final state |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in runs {
        let c = &r.cross_track;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1} | {} ({} / {}) | {} | {} | {}{} |",
            r.run_id,
            r.planner,
            r.presence_label(),
            r.plans_followed,
            c.n,
            cm(c.mean),
            cm(c.std),
            cm(c.rmse),
            cm(c.max_abs),
            cm(c.p95_abs),
            cm(r.goal_error_m),
            opt_cm(r.goal_error_true_m),
            opt_cm(r.goal_error_online_m),
            r.duration_s,
            r.detections,
            r.detections_masked,
            r.detections_used_offline,
            r.nees_online_vs_reference
                .map_or_else(|| "-".into(), |v| format!("{v:.2}")),
            nees_cell(r.nees_online_vs_truth, r.nees_series_vs_truth.as_ref()),
            r.final_state.as_deref().unwrap_or("-"),
            log_state(r),
        );
    }
    damaged_logs(&mut s, runs);
    paired_table(&mut s, runs, planners);
    consistency_table(&mut s, runs);
    pose_error_tables(&mut s, runs);
    s
}

/// The per-run table's note on an incomplete or damaged log.
fn log_state(r: &RunAnalysis) -> String {
    let mut notes = Vec::new();
    if r.truncated.is_some() {
        notes.push("log truncated".to_string());
    }
    if !r.damaged.is_empty() {
        let n = r.damaged.len();
        notes.push(format!(
            "log damaged: {n} gap{}",
            if n == 1 { "" } else { "s" }
        ));
    }
    if notes.is_empty() {
        String::new()
    } else {
        format!(" ({})", notes.join(", "))
    }
}

/// The gaps of every damaged log: what was skipped, when, and what it held.
fn damaged_logs(s: &mut String, runs: &[RunAnalysis]) {
    if runs.iter().all(|r| r.damaged.is_empty()) {
        return;
    }
    let _ = writeln!(
        s,
        "\n## Damaged logs\n\nStretches that could not be read (every intact chunk around them was analysed):\n"
    );
    for r in runs.iter().filter(|r| !r.damaged.is_empty()) {
        for d in &r.damaged {
            let _ = writeln!(s, "- {} ({}): {d}", r.run_id, r.log_path.display());
        }
    }
}

/// Every planner against the first, run by run: the runs of a trial are paired (same presence
/// configuration, same noise seed; their ids differ only in the planner's name), so each pair's
/// difference cancels the seed's luck. Mean difference with its 95 % paired-bootstrap interval,
/// for the true goal error and the true localisation error at the stop (simulation).
fn paired_table(s: &mut String, runs: &[RunAnalysis], planners: &[PlannerSummary]) {
    let Some(base) = planners.first() else { return };
    let key = |r: &RunAnalysis| {
        r.run_id
            .strip_prefix(&format!("{}-", r.planner))
            .map(str::to_string)
    };
    type Metric = fn(&RunAnalysis) -> Option<f64>;
    let metrics: [(&str, Metric); 2] = [
        ("true goal error", |r| r.goal_error_true_m),
        ("true localisation error at stop", |r| {
            r.localisation_error_true_m
        }),
    ];
    let mut rows = Vec::new();
    for other in planners.iter().skip(1) {
        for (name, metric) in metrics {
            let diffs: Vec<f64> = runs
                .iter()
                .filter(|r| r.planner == other.planner)
                .filter_map(|r| {
                    let k = key(r)?;
                    let b = runs
                        .iter()
                        .find(|b| b.planner == base.planner && key(b).as_deref() == Some(&k))?;
                    Some(metric(r)? - metric(b)?)
                })
                .collect();
            if let Some(p) = super::stats::paired_bootstrap(&diffs) {
                rows.push(format!(
                    "| {} - {} | {name} | {} | {:+.1} | [{:+.1}, {:+.1}] |",
                    other.planner,
                    base.planner,
                    p.n,
                    100.0 * p.mean,
                    100.0 * p.lower95,
                    100.0 * p.upper95
                ));
            }
        }
    }
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\n## Paired comparison\n\nRuns paired by presence configuration and noise seed; \
         difference of each pair in cm, mean with the 95 % paired-bootstrap interval (an \
         interval that excludes 0 is a difference the seeds' luck does not explain).\n\n\
         | planners | metric | pairs | mean difference (cm) | 95 % interval (cm) |\n|---|---|---|---|---|"
    );
    for r in rows {
        let _ = writeln!(s, "{r}");
    }
}

/// "mean (x % in 95 % bounds, slope y/min)" of a NEES series.
fn nees_series_cell(s: Option<&NeesSeries>) -> String {
    let Some(s) = s.filter(|s| !s.nees.is_empty()) else {
        return "-".into();
    };
    let mean = s.nees.iter().sum::<f64>() / s.nees.len() as f64;
    format!(
        "{mean:.2} ({:.0} %, slope {}/min)",
        100.0 * s.fraction_inside.unwrap_or(f64::NAN),
        s.slope_per_min
            .map_or_else(|| "-".into(), |v| format!("{v:+.2}"))
    )
}

/// Median of `v` (`None` when empty).
fn median(v: &mut [f64]) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => v.get(n / 2).copied(),
        _ => Some((v[n / 2 - 1] + v[n / 2]) / 2.0),
    }
}

/// Is the filter consistent? NEES (3 dof) of the online estimate and of the offline
/// re-estimate against the truth, NIS (2 dof) of the updates (the check without truth), and
/// the true localisation error at the stop; then the pooled figures a reader compares with 3,
/// 95 % and 2.
fn consistency_table(s: &mut String, runs: &[RunAnalysis]) {
    let _ = writeln!(
        s,
        "\n## Filter consistency\n\nNEES: mean (share of samples inside the chi-square(3) 95 % \
         bounds, least-squares slope per minute); 3, 95 % and 0 for a consistent filter. NIS: \
         mean of the range/bearing updates (share inside the chi-square(2) 95 % bounds); 2 and \
         95 % when the noise model fits.\n"
    );
    let _ = writeln!(
        s,
        "| run | planner | NEES online vs truth | NEES re-estimate vs truth | NIS (updates) | true localisation error at stop (cm) |\n|---|---|---|---|---|---|"
    );
    let mut means = Vec::new();
    let (mut inside, mut total) = (0.0, 0usize);
    let mut max_slope: Option<f64> = None;
    let (mut nis_sum, mut nis_n, mut nis_in) = (0.0, 0usize, 0.0);
    for r in runs {
        let online = r.nees_series_vs_truth.as_ref();
        if let Some(o) = online.filter(|o| !o.nees.is_empty()) {
            means.push(o.nees.iter().sum::<f64>() / o.nees.len() as f64);
            inside += o.fraction_inside.unwrap_or(0.0) * o.nees.len() as f64;
            total += o.nees.len();
            if let Some(k) = o.slope_per_min {
                max_slope = Some(max_slope.map_or(k, |m: f64| m.max(k)));
            }
        }
        let n = r.nis.nis.len();
        nis_sum += r.nis.nis.iter().sum::<f64>();
        nis_n += n;
        nis_in += r.nis.fraction_inside.unwrap_or(0.0) * n as f64;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            r.run_id,
            r.planner,
            nees_series_cell(online),
            nees_series_cell(r.nees_series_reference_vs_truth.as_ref()),
            match (r.nis.mean, r.nis.fraction_inside) {
                (Some(m), Some(f)) => format!("{m:.2} ({:.0} %, {n} updates)", 100.0 * f),
                _ => "-".into(),
            },
            opt_cm(r.localisation_error_true_m),
        );
    }
    if let Some(m) = median(&mut means) {
        let _ = writeln!(
            s,
            "\nPooled over {} runs: median of the per-run mean NEES (online vs truth) {m:.2}; \
             {:.1} % of {total} samples inside the 95 % bounds; steepest NEES slope {}/min.",
            means.len(),
            100.0 * inside / total.max(1) as f64,
            max_slope.map_or_else(|| "-".into(), |v| format!("{v:+.2}")),
        );
    }
    if nis_n > 0 {
        let _ = writeln!(
            s,
            "NIS pooled over {nis_n} updates: mean {:.2}, {:.1} % inside the chi-square(2) 95 % \
             bounds.",
            nis_sum / nis_n as f64,
            100.0 * nis_in / nis_n as f64,
        );
    }
}

/// Mean NEES with the fraction of samples inside the chi-square(3) 95 % bounds.
fn nees_cell(mean: Option<f64>, series: Option<&NeesSeries>) -> String {
    match (mean, series.and_then(|s| s.fraction_inside)) {
        (Some(m), Some(f)) => format!("{m:.2} ({:.0} % in 95 % bounds)", 100.0 * f),
        (Some(m), None) => format!("{m:.2}"),
        _ => "-".into(),
    }
}

fn deg(x: f64) -> String {
    if x.is_finite() {
        format!("{:.2}", x.to_degrees())
    } else {
        "-".into()
    }
}

fn stats_cells(t: Option<&PoseErrorStats>, r: Option<&PoseErrorStats>) -> String {
    let t = t.copied();
    let r = r.copied();
    match (t, r) {
        (Some(t), Some(r)) => format!(
            "{} | {} | {} | {} | {} | {} | {} | {} | {} | {}",
            t.n,
            cm(t.rmse),
            cm(t.mean),
            cm(t.median),
            cm(t.std),
            cm(t.min),
            cm(t.max),
            deg(r.rmse),
            deg(r.mean),
            deg(r.max)
        ),
        _ => "0 | - | - | - | - | - | - | - | - | -".into(),
    }
}

/// The APE and RPE tables of summary.md (evo's statistics; translation in cm, rotation in deg).
fn pose_error_tables(s: &mut String, runs: &[RunAnalysis]) {
    let header = "| run | against | pairs | trans RMSE (cm) | mean | median | std | min | max | rot RMSE (deg) | mean | max |";
    let rule = "|---|---|---|---|---|---|---|---|---|---|---|---|";
    type Pick = fn(&RunAnalysis) -> [(&'static str, Option<&PoseError>); 2];
    let tables: [(&str, Pick); 2] = [
        (
            "Absolute pose error of the online estimate (evo APE, no alignment)",
            |r| {
                [
                    ("re-estimate", Some(&r.ape_online_vs_reference)),
                    ("truth", r.ape_online_vs_truth.as_ref()),
                ]
            },
        ),
        (
            "Relative pose error of the online estimate (evo RPE, consecutive frames)",
            |r| {
                [
                    ("re-estimate", Some(&r.rpe_online_vs_reference)),
                    ("truth", r.rpe_online_vs_truth.as_ref()),
                ]
            },
        ),
    ];
    for (title, pick) in tables {
        let _ = writeln!(s, "\n## {title}\n\n{header}\n{rule}");
        for r in runs {
            for (against, e) in pick(r) {
                let Some(e) = e else { continue };
                let _ = writeln!(
                    s,
                    "| {} | {against} | {} |",
                    r.run_id,
                    stats_cells(e.translation.as_ref(), e.rotation.as_ref())
                );
            }
        }
    }
}

fn csv_err(path: &Path, e: csv::Error) -> AnalysisError {
    out_err(path, e)
}

fn opt(x: Option<f64>) -> String {
    x.map_or_else(String::new, |v| format!("{v}"))
}

/// The RMSE of the translation (`true`) or rotation part, empty when unknown.
fn rmse(e: Option<&PoseError>, translation: bool) -> String {
    let s = e.and_then(|e| {
        if translation {
            e.translation
        } else {
            e.rotation
        }
    });
    opt(s.map(|s| s.rmse))
}

fn write_runs_csv(path: &Path, runs: &[RunAnalysis]) -> Result<(), AnalysisError> {
    let mut w = csv::Writer::from_path(path).map_err(|e| csv_err(path, e))?;
    w.write_record([
        "run_id",
        "planner",
        "presence_known",
        "present_tag_ids",
        "absent_tag_ids",
        "ignored_tag_ids",
        "samples",
        "cross_track_mean_m",
        "cross_track_std_m",
        "cross_track_rmse_m",
        "cross_track_max_abs_m",
        "cross_track_p95_abs_m",
        "goal_error_m",
        "goal_error_true_m",
        "goal_error_online_m",
        "duration_s",
        "detections",
        "detections_masked",
        "detections_used_offline",
        "nees_online_vs_reference",
        "nees_online_vs_truth",
        "ape_vs_reference_trans_rmse_m",
        "ape_vs_reference_rot_rmse_rad",
        "rpe_vs_reference_trans_rmse_m",
        "rpe_vs_reference_rot_rmse_rad",
        "ape_vs_truth_trans_rmse_m",
        "ape_vs_truth_rot_rmse_rad",
        "rpe_vs_truth_trans_rmse_m",
        "rpe_vs_truth_rot_rmse_rad",
        "goal_tolerance_m",
        "final_state",
        "truncated",
        "log_path",
    ])
    .map_err(|e| csv_err(path, e))?;
    let ids = |v: &[u32]| {
        v.iter()
            .map(|i| i.to_string())
            .collect::<Vec<_>>()
            .join(" ")
    };
    for r in runs {
        let c = &r.cross_track;
        w.write_record([
            r.run_id.clone(),
            r.planner.clone(),
            r.presence_known.to_string(),
            ids(&r.present_tag_ids),
            ids(&r.absent_tag_ids),
            ids(&r.ignored_tag_ids),
            c.n.to_string(),
            c.mean.to_string(),
            c.std.to_string(),
            c.rmse.to_string(),
            c.max_abs.to_string(),
            c.p95_abs.to_string(),
            r.goal_error_m.to_string(),
            opt(r.goal_error_true_m),
            opt(r.goal_error_online_m),
            r.duration_s.to_string(),
            r.detections.to_string(),
            r.detections_masked.to_string(),
            r.detections_used_offline.to_string(),
            opt(r.nees_online_vs_reference),
            opt(r.nees_online_vs_truth),
            rmse(Some(&r.ape_online_vs_reference), true),
            rmse(Some(&r.ape_online_vs_reference), false),
            rmse(Some(&r.rpe_online_vs_reference), true),
            rmse(Some(&r.rpe_online_vs_reference), false),
            rmse(r.ape_online_vs_truth.as_ref(), true),
            rmse(r.ape_online_vs_truth.as_ref(), false),
            rmse(r.rpe_online_vs_truth.as_ref(), true),
            rmse(r.rpe_online_vs_truth.as_ref(), false),
            opt(r.goal_tolerance_m),
            r.final_state.clone().unwrap_or_default(),
            r.truncated.clone().unwrap_or_default(),
            r.log_path.display().to_string(),
        ])
        .map_err(|e| csv_err(path, e))?;
    }
    w.flush().map_err(|e| out_err(path, e))
}

fn write_planners_csv(path: &Path, planners: &[PlannerSummary]) -> Result<(), AnalysisError> {
    let mut w = csv::Writer::from_path(path).map_err(|e| csv_err(path, e))?;
    w.write_record([
        "planner",
        "runs",
        "goal_error_mean_m",
        "goal_error_std_m",
        "goal_error_true_mean_m",
        "goal_error_true_std_m",
        "cross_track_mean_m",
        "cross_track_std_m",
        "cross_track_rmse_m",
        "cross_track_max_abs_m",
        "cross_track_p95_abs_m",
        "duration_mean_s",
    ])
    .map_err(|e| csv_err(path, e))?;
    for p in planners {
        let c = p.cross_track.unwrap_or_default();
        w.write_record([
            p.planner.clone(),
            p.runs.to_string(),
            p.goal_error_mean_m.to_string(),
            p.goal_error_std_m.to_string(),
            opt(p.goal_error_true_mean_m),
            opt(p.goal_error_true_std_m),
            c.mean.to_string(),
            c.std.to_string(),
            c.rmse.to_string(),
            c.max_abs.to_string(),
            c.p95_abs.to_string(),
            p.duration_mean_s.to_string(),
        ])
        .map_err(|e| csv_err(path, e))?;
    }
    w.flush().map_err(|e| out_err(path, e))
}

/// A trajectory as parallel arrays, for JSON.
#[derive(Serialize)]
struct TrajectoryJson {
    stamp_s: Vec<f64>,
    x_m: Vec<f64>,
    y_m: Vec<f64>,
    theta_rad: Vec<f64>,
}

impl TrajectoryJson {
    fn of(t: &[TrajectoryPoint]) -> Self {
        Self {
            stamp_s: t.iter().map(|p| p.stamp.as_secs_f64()).collect(),
            x_m: t
                .iter()
                .map(|p| p.map_from_robot.translation.vector.x)
                .collect(),
            y_m: t
                .iter()
                .map(|p| p.map_from_robot.translation.vector.y)
                .collect(),
            theta_rad: t
                .iter()
                .map(|p| p.map_from_robot.rotation.angle())
                .collect(),
        }
    }
}

#[derive(Serialize)]
struct RunJson<'a> {
    run_id: &'a str,
    planner: &'a str,
    log_path: String,
    presence_known: bool,
    present_tag_ids: &'a [u32],
    absent_tag_ids: &'a [u32],
    ignored_tag_ids: &'a [u32],
    plan_node_ids: &'a [usize],
    plan_xy_m: &'a [[f64; 2]],
    plans_followed: usize,
    followed_plans: &'a [super::FollowedPlan],
    nominal_xy_m: &'a [[f64; 2]],
    reference: super::ReferenceKind,
    sample_arc_length_m: &'a [f64],
    sample_xy_m: &'a [[f64; 2]],
    cross_track_m: &'a [f64],
    cross_track: &'a super::stats::ErrorStats,
    cross_track_true_m: Option<&'a [f64]>,
    goal_xy_m: [f64; 2],
    goal_error_m: f64,
    goal_error_true_m: Option<f64>,
    goal_error_online_m: Option<f64>,
    duration_s: f64,
    nees_online_vs_reference: Option<f64>,
    nees_online_vs_truth: Option<f64>,
    goal_tolerance_m: Option<f64>,
    ape_online_vs_reference: &'a PoseError,
    rpe_online_vs_reference: &'a PoseError,
    ape_online_vs_truth: Option<&'a PoseError>,
    rpe_online_vs_truth: Option<&'a PoseError>,
    nees_series_vs_reference: &'a NeesSeries,
    nees_series_vs_truth: Option<&'a NeesSeries>,
    nees_series_reference_vs_truth: Option<&'a NeesSeries>,
    nis: &'a super::pose_error::NisSeries,
    localisation_error_true_m: Option<f64>,
    truncated: &'a Option<String>,
    damaged: &'a [String],
    online: TrajectoryJson,
    reference_trajectory: TrajectoryJson,
    ground_truth: TrajectoryJson,
}

#[derive(Serialize)]
struct AnalysisJson<'a> {
    crate_version: &'static str,
    convention: &'static str,
    runs: Vec<RunJson<'a>>,
    planners: &'a [PlannerSummary],
}

/// JSON with every run's raw arrays and trajectories, and the planner aggregates.
pub fn json(
    runs: &[RunAnalysis],
    planners: &[PlannerSummary],
) -> Result<String, serde_json::Error> {
    let doc = AnalysisJson {
        crate_version: env!("CARGO_PKG_VERSION"),
        convention: "metres, seconds, radians, map frame; cross-track error positive = robot left of the nominal path (Nav2)",
        runs: runs
            .iter()
            .map(|r| RunJson {
                run_id: &r.run_id,
                planner: &r.planner,
                log_path: r.log_path.display().to_string(),
                presence_known: r.presence_known,
                present_tag_ids: &r.present_tag_ids,
                absent_tag_ids: &r.absent_tag_ids,
                ignored_tag_ids: &r.ignored_tag_ids,
                plan_node_ids: &r.plan_node_ids,
                plan_xy_m: &r.plan_xy_m,
                plans_followed: r.plans_followed,
                followed_plans: &r.followed_plans,
                nominal_xy_m: &r.nominal_xy_m,
                reference: r.reference,
                sample_arc_length_m: &r.sample_arc_length_m,
                sample_xy_m: &r.sample_xy_m,
                cross_track_m: &r.cross_track_m,
                cross_track: &r.cross_track,
                cross_track_true_m: r.cross_track_true_m.as_deref(),
                goal_xy_m: r.goal_xy_m,
                goal_error_m: r.goal_error_m,
                goal_error_true_m: r.goal_error_true_m,
                goal_error_online_m: r.goal_error_online_m,
                duration_s: r.duration_s,
                nees_online_vs_reference: r.nees_online_vs_reference,
                nees_online_vs_truth: r.nees_online_vs_truth,
                goal_tolerance_m: r.goal_tolerance_m,
                ape_online_vs_reference: &r.ape_online_vs_reference,
                rpe_online_vs_reference: &r.rpe_online_vs_reference,
                ape_online_vs_truth: r.ape_online_vs_truth.as_ref(),
                rpe_online_vs_truth: r.rpe_online_vs_truth.as_ref(),
                nees_series_vs_reference: &r.nees_series_vs_reference,
                nees_series_vs_truth: r.nees_series_vs_truth.as_ref(),
                nees_series_reference_vs_truth: r.nees_series_reference_vs_truth.as_ref(),
                nis: &r.nis,
                localisation_error_true_m: r.localisation_error_true_m,
                truncated: &r.truncated,
                damaged: &r.damaged,
                online: TrajectoryJson::of(&r.online),
                reference_trajectory: TrajectoryJson::of(&r.reference_trajectory),
                ground_truth: TrajectoryJson::of(&r.ground_truth),
            })
            .collect(),
        planners,
    };
    serde_json::to_string_pretty(&doc)
}

/// Writes every output into `out_dir` (created if needed). `landmarks` are drawn on the
/// trajectory plot (from the first run's metadata); `condition` (e.g. the trial's absence mode
/// and drift scale) goes into the plot titles and the summary.
pub fn write_report(
    out_dir: &Path,
    runs: &[RunAnalysis],
    planners: &[PlannerSummary],
    landmarks: &[LandmarkInfo],
    condition: Option<&str>,
) -> Result<ReportFiles, AnalysisError> {
    let mut files = ReportFiles::default();
    std::fs::create_dir_all(out_dir).map_err(|e| out_err(out_dir, e))?;
    let label = super::plots::condition_label(runs, condition);
    let md = format!(
        "# Run analysis\n\nCondition: {label}.\n\nCross-track error of the reference trajectory (the estimator re-run offline with every detection) against the nominal path sampled every metre; positive = robot left of the path. Goal error = |final reference position - goal node|.\n\n{}",
        markdown(runs, planners)
    );
    write_file(&out_dir.join("summary.md"), &md, &mut files)?;
    let p = out_dir.join("runs.csv");
    write_runs_csv(&p, runs)?;
    files.files.push(p);
    let p = out_dir.join("planners.csv");
    write_planners_csv(&p, planners)?;
    files.files.push(p);
    let p = out_dir.join("analysis.json");
    let text = json(runs, planners).map_err(|e| out_err(&p, e))?;
    write_file(&p, &text, &mut files)?;
    let tum_dir = out_dir.join("tum");
    std::fs::create_dir_all(&tum_dir).map_err(|e| out_err(&tum_dir, e))?;
    for r in runs {
        let stem = file_stem(&r.run_id);
        for (suffix, t) in [
            ("online", &r.online),
            ("reference", &r.reference_trajectory),
            ("truth", &r.ground_truth),
        ] {
            if t.is_empty() {
                continue;
            }
            let p = tum_dir.join(format!("{stem}.{suffix}.tum"));
            write_file(&p, &tum_text(t), &mut files)?;
        }
    }
    for p in super::plots::write_plots(out_dir, runs, planners, landmarks, &label)? {
        files.files.push(p);
    }
    Ok(files)
}
