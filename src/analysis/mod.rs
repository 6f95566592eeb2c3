//! Post-run analysis of run logs, as in the paper's real-robot experiment: the ground-truth
//! trajectory from re-running the estimator offline over the log with every detection (an
//! empty ignore list), its cross-track error against the nominal path, goal error, statistics
//! per run and per planner, and the files that report them.
//!
//! What flows in: [`RunLogData`](crate::runlog::RunLogData) (from `runlog::read_run_log`).
//! What flows out: [`RunAnalysis`] per log, [`PlannerSummary`] per planner, and, through
//! [`report::write_report`], a Markdown and CSV summary, JSON with the raw arrays and stamps,
//! TUM trajectories (online estimate, re-estimate, and the simulator's truth when logged) for
//! evo, and SVG plots.
//!
//! Pieces: [`crosstrack`] (sampling the nominal path every metre, two-way nearest-neighbour
//! matching, signed error, positive = left), [`stats`], [`pose_error`] (APE and RPE as evo
//! computes them, NEES over time with chi-square bounds), [`reestimate`] (the offline estimator
//! run, optional RTS smoothing), [`report`], [`plots`].

pub mod calibrate;
pub mod crosstrack;
pub mod followed;
pub mod pipeline;
pub mod plots;
pub mod pose_error;
pub mod reestimate;
pub mod report;
pub mod stats;

use std::collections::BTreeMap;
use std::path::PathBuf;

use nalgebra::{Matrix3, Point2};
use serde::{Deserialize, Serialize};

use crate::geometry::{Pose2, log};
use crate::runlog::{RunLogData, RunLogError};
use crate::types::Stamp;
use crosstrack::{NominalSample, cross_track_errors, sample_path};
use followed::{FollowedPlan, followed_path, followed_plans};
use pose_error::{NeesSeries, NisSeries, PoseError, ape, nees_series, nis_series, rpe};
use stats::{ErrorStats, mean_std};

/// Most nominal-path samples per run (`plan length / spacing_m`): 10^7 samples of 48 bytes are
/// ~0.5 GB, before the cross-track computation's own.
pub const MAX_NOMINAL_SAMPLES: usize = 10_000_000;

/// Largest stamp difference at which two trajectories' poses are compared, s (the simulator's
/// truth is sampled at the estimate rate on its own clock, so 10 ms, evo's default, can miss).
pub const ASSOCIATION_MAX_DT_S: f64 = 0.05;

/// Errors of the analysis. Each names the log it concerns.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] RunLogError),
    /// The log lacks something the analysis needs (a plan, odometry, estimator metadata).
    #[error("{}: {what}", path.display())]
    Missing { path: PathBuf, what: String },
    /// The offline estimator could not run.
    #[error("{}: re-estimation: {message}", path.display())]
    Reestimate { path: PathBuf, message: String },
    /// Writing an output failed.
    #[error("{}: {message}", path.display())]
    Output { path: PathBuf, message: String },
}

/// One pose of a trajectory, map frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    /// Time of validity.
    pub stamp: Stamp,
    /// `map_from_robot`.
    pub map_from_robot: Pose2,
    /// Body-frame (x, y, theta) covariance, when the source has one.
    pub covariance_body: Option<Matrix3<f64>>,
}

impl TrajectoryPoint {
    /// The position, metres.
    pub fn position(&self) -> Point2<f64> {
        Point2::from(self.map_from_robot.translation.vector)
    }
}

/// Which trajectory stood in for ground truth.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceKind {
    /// The estimator re-run offline with every detection (the paper's ground truth).
    Reestimate,
    /// The same, RTS-smoothed.
    Smoothed,
}

/// Options of the analysis.
#[derive(Clone, Debug, PartialEq)]
pub struct AnalysisOptions {
    /// Spacing of the nominal-path samples, metres (the paper: 1).
    pub spacing_m: f64,
    /// Smooth the re-estimate with Rauch-Tung-Striebel and use it as the reference.
    pub smooth: bool,
    /// Pose pairs `delta` frames apart for the RPE (evo's `--delta`, unit frames; 0 = 1).
    pub rpe_delta_frames: usize,
    /// The condition the runs were made under, for plot titles and summary.md (e.g.
    /// `absence: ignore list, odometry drift x2`; `brule trial` fills it). Planners and the
    /// absence mode seen in the logs are named anyway.
    pub condition: Option<String>,
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        Self {
            spacing_m: 1.0,
            smooth: false,
            rpe_delta_frames: 1,
            condition: None,
        }
    }
}

/// The analysis of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunAnalysis {
    /// The log analysed.
    pub log_path: PathBuf,
    /// Run name from the metadata (the file stem if empty).
    pub run_id: String,
    /// Planner of the plan executed.
    pub planner: String,
    /// Tags present in this run's world.
    pub present_tag_ids: Vec<u32>,
    /// Tags absent in this run's world.
    pub absent_tag_ids: Vec<u32>,
    /// Tags the online estimator ignored (absent by fiat, as on Spot).
    #[serde(default)]
    pub ignored_tag_ids: Vec<u32>,
    /// Whether the world's presence is known (false for a real robot: then the present and
    /// absent lists are empty and mean nothing).
    #[serde(default = "presence_known_default")]
    pub presence_known: bool,
    /// Roadmap node ids of the plan (the first plan of the log).
    pub plan_node_ids: Vec<usize>,
    /// Plan node positions, map frame, metres (the first plan of the log).
    pub plan_xy_m: Vec<[f64; 2]>,
    /// How many plans the run followed: 1 + the replans the executor switched to.
    #[serde(default = "one")]
    pub plans_followed: usize,
    /// Every plan the run followed, in order (the first is `plan_xy_m`).
    #[serde(default)]
    pub followed_plans: Vec<FollowedPlan>,
    /// The nominal path cross-track is measured against, map frame, metres: the followed
    /// path (each plan from where the robot took it up, see [`followed`]); the first plan's
    /// nodes when the run did not replan.
    #[serde(default)]
    pub nominal_xy_m: Vec<[f64; 2]>,
    /// Arc length of each nominal sample, metres.
    pub sample_arc_length_m: Vec<f64>,
    /// Position of each nominal sample, metres.
    pub sample_xy_m: Vec<[f64; 2]>,
    /// What the reference trajectory is.
    pub reference: ReferenceKind,
    /// Cross-track error of the reference at each nominal sample, metres, positive = left.
    pub cross_track_m: Vec<f64>,
    /// Statistics of `cross_track_m`.
    pub cross_track: ErrorStats,
    /// Cross-track error of the simulator's true trajectory, when logged.
    pub cross_track_true_m: Option<Vec<f64>>,
    /// Statistics of `cross_track_true_m`.
    pub cross_track_true: Option<ErrorStats>,
    /// The goal (last plan node), metres.
    pub goal_xy_m: [f64; 2],
    /// |final reference position - goal|, metres (the paper's goal error).
    pub goal_error_m: f64,
    /// |final online estimate - goal|, metres.
    pub goal_error_online_m: Option<f64>,
    /// |final true position - goal|, metres (simulation).
    pub goal_error_true_m: Option<f64>,
    /// |final online estimate - true position at its stamp|, metres (simulation): the true
    /// localisation error at the stop, which the goal tolerance does not hide.
    #[serde(default)]
    pub localisation_error_true_m: Option<f64>,
    /// The executor's goal tolerance from the logged launch config, metres.
    #[serde(default)]
    pub goal_tolerance_m: Option<f64>,
    /// From the plan to the executor's final state (or the last odometry), seconds.
    pub duration_s: f64,
    /// The executor's last state name, if logged.
    pub final_state: Option<String>,
    /// Mean NEES (3 dof) of the online estimate against the reference at the online stamps.
    pub nees_online_vs_reference: Option<f64>,
    /// Mean NEES (3 dof) of the online estimate against the simulator's truth.
    pub nees_online_vs_truth: Option<f64>,
    /// APE of the online estimate against the reference.
    #[serde(default)]
    pub ape_online_vs_reference: PoseError,
    /// RPE of the online estimate against the reference.
    #[serde(default)]
    pub rpe_online_vs_reference: PoseError,
    /// APE of the online estimate against the simulator's truth, when logged.
    #[serde(default)]
    pub ape_online_vs_truth: Option<PoseError>,
    /// RPE of the online estimate against the simulator's truth, when logged.
    #[serde(default)]
    pub rpe_online_vs_truth: Option<PoseError>,
    /// NEES over time of the online estimate against the reference.
    #[serde(default)]
    pub nees_series_vs_reference: NeesSeries,
    /// NEES over time of the online estimate against the truth, when logged.
    #[serde(default)]
    pub nees_series_vs_truth: Option<NeesSeries>,
    /// NEES over time of the offline re-estimate (the reference) against the truth, when
    /// logged: the offline filter must be consistent too.
    #[serde(default)]
    pub nees_series_reference_vs_truth: Option<NeesSeries>,
    /// NIS of the re-estimate's range/bearing updates (needs no truth: the check a real robot
    /// run gets).
    #[serde(default)]
    pub nis: NisSeries,
    /// Detections in the log, and how many the online estimator masked.
    pub detections: usize,
    /// Masked detections.
    pub detections_masked: usize,
    /// Detections the offline re-estimate used.
    pub detections_used_offline: usize,
    /// Why the log is incomplete, if it is.
    pub truncated: Option<String>,
    /// The damaged stretches of the log (a damaged chunk or record, skipped; every intact
    /// chunk around them analysed), one line each: bytes, reason, log-time range, messages
    /// lost per topic ([`crate::runlog::DamagedRegion`]).
    #[serde(default)]
    pub damaged: Vec<String>,
    /// The online estimate.
    pub online: Vec<TrajectoryPoint>,
    /// The reference trajectory (re-estimate or smoothed).
    pub reference_trajectory: Vec<TrajectoryPoint>,
    /// The simulator's truth, when logged.
    pub ground_truth: Vec<TrajectoryPoint>,
}

fn presence_known_default() -> bool {
    true
}

fn one() -> usize {
    1
}

impl RunAnalysis {
    /// How absence was made in this run: `ignore list` (tags masked from the estimator),
    /// `physical` (tags absent from the world), `none`, or `unknown` (a real robot).
    pub fn absence_mode(&self) -> &'static str {
        if !self.ignored_tag_ids.is_empty() {
            "ignore list"
        } else if !self.presence_known {
            "unknown"
        } else if !self.absent_tag_ids.is_empty() {
            "physical"
        } else {
            "none"
        }
    }

    /// A label of the presence configuration: `present 200,206 / absent 209 / ignored 206`.
    pub fn presence_label(&self) -> String {
        let ids = |v: &[u32]| {
            v.iter()
                .map(|i| i.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        let mut parts = Vec::new();
        if !self.presence_known {
            parts.push("presence unknown".to_string());
        }
        if !self.present_tag_ids.is_empty() {
            parts.push(format!("present {}", ids(&self.present_tag_ids)));
        }
        if !self.absent_tag_ids.is_empty() {
            parts.push(format!("absent {}", ids(&self.absent_tag_ids)));
        }
        if !self.ignored_tag_ids.is_empty() {
            parts.push(format!("ignored {}", ids(&self.ignored_tag_ids)));
        }
        if parts.is_empty() {
            "-".into()
        } else {
            parts.join(" / ")
        }
    }
}

/// Aggregates over the runs of one planner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannerSummary {
    /// The planner.
    pub planner: String,
    /// Number of runs.
    pub runs: usize,
    /// Mean and std of the per-run goal errors, metres.
    pub goal_error_mean_m: f64,
    /// Sample standard deviation of the goal errors, metres.
    pub goal_error_std_m: f64,
    /// The goal errors, one per run, metres.
    pub goal_errors_m: Vec<f64>,
    /// Statistics of all cross-track errors of all runs pooled.
    pub cross_track: Option<ErrorStats>,
    /// Mean duration, seconds.
    pub duration_mean_s: f64,
    /// Per arc-length bin (nominal sample spacing): bin centre, mean and std across runs.
    pub band_arc_length_m: Vec<f64>,
    /// Mean cross-track error of the bin, metres.
    pub band_mean_m: Vec<f64>,
    /// Sample standard deviation across runs of the bin, metres (0 with one run).
    pub band_std_m: Vec<f64>,
    /// Mean and std of the true goal errors (simulation), metres.
    pub goal_error_true_mean_m: Option<f64>,
    /// Sample standard deviation of the true goal errors, metres.
    pub goal_error_true_std_m: Option<f64>,
}

/// The reference trajectory and the offline estimator's bookkeeping, as [`analyze_run`] takes it.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// What it is.
    pub kind: ReferenceKind,
    /// The poses.
    pub trajectory: Vec<TrajectoryPoint>,
    /// Detections the offline estimator used.
    pub detections_used: usize,
    /// The normalised innovation squared of each of those updates (chi-square 2 dof when the
    /// noise model fits), with the detection's stamp.
    pub nis: Vec<(Stamp, f64)>,
    /// Sum over those updates of the Gaussian log-likelihood of the innovation,
    /// `-(ln det S + NIS + 2 ln 2 pi) / 2`: what `brule calibrate --against innovations`
    /// maximises.
    pub innovation_log_likelihood: f64,
}

fn missing(data: &RunLogData, what: impl Into<String>) -> AnalysisError {
    AnalysisError::Missing {
        path: data.path.clone(),
        what: what.into(),
    }
}

/// The pose of `traj` nearest in time to `stamp` (trajectories are in stamp order).
pub(crate) fn at_stamp(traj: &[TrajectoryPoint], stamp: Stamp) -> Option<&TrajectoryPoint> {
    let i = traj.partition_point(|p| p.stamp < stamp);
    let after = traj.get(i);
    let before = i.checked_sub(1).and_then(|j| traj.get(j));
    match (before, after) {
        (Some(b), Some(a)) => {
            if stamp.nanos - b.stamp.nanos <= a.stamp.nanos - stamp.nanos {
                Some(b)
            } else {
                Some(a)
            }
        }
        (Some(b), None) => Some(b),
        (None, a) => a,
    }
}

/// The goal tolerance in a launch config's text (`execution.goal.goal_tolerance_m`, else the
/// executor's default), metres; `None` when the text is not a YAML mapping (an older log, or
/// one whose config could not be read).
pub fn goal_tolerance_from_config(config_yaml: &str) -> Option<f64> {
    let v: serde_json::Value = serde_saphyr::from_str(config_yaml).ok()?;
    if !v.is_object() {
        return None;
    }
    Some(
        v.pointer("/execution/goal/goal_tolerance_m")
            .and_then(serde_json::Value::as_f64)
            .unwrap_or_else(|| {
                crate::execution::checks::GoalCheckParams::default().goal_tolerance_m
            }),
    )
}

/// Mean NEES of `estimate` (with covariances) against `truth`, matched by nearest stamp within
/// `max_dt_s`: `d = log(estimate^-1 truth)` in the estimate's body frame, `d^T P^-1 d`. For a
/// consistent estimator it averages 3.
pub fn mean_nees(
    estimate: &[TrajectoryPoint],
    truth: &[TrajectoryPoint],
    max_dt_s: f64,
) -> Option<f64> {
    let mut sum = 0.0;
    let mut n = 0usize;
    for e in estimate {
        let Some(cov) = e.covariance_body else {
            continue;
        };
        let Some(t) = at_stamp(truth, e.stamp) else {
            continue;
        };
        if t.stamp.seconds_since(e.stamp).abs() > max_dt_s {
            continue;
        }
        let Some(inv) = cov.try_inverse() else {
            continue;
        };
        let d = log(&(e.map_from_robot.inverse() * t.map_from_robot));
        let v = (d.transpose() * inv * d)[(0, 0)];
        if v.is_finite() {
            sum += v;
            n += 1;
        }
    }
    (n > 0).then(|| sum / n as f64)
}

/// Analyses one run given its reference trajectory (see [`reestimate::reestimate`]).
pub fn analyze_run(
    data: &RunLogData,
    reference: Reference,
    options: &AnalysisOptions,
) -> Result<RunAnalysis, AnalysisError> {
    let plan = data
        .plans
        .first()
        .ok_or_else(|| missing(data, "no plan in the log (topic /brule/plan)"))?;
    let positions = |p: &crate::runlog::LoggedPlan| -> Vec<Point2<f64>> {
        p.report
            .map_from_waypoints
            .iter()
            .map(|w| Point2::from(w.translation.vector))
            .collect()
    };
    let plan_xy = positions(plan);
    let followed = followed_plans(data);
    let followed_xy: Vec<Vec<Point2<f64>>> = followed.iter().map(|(_, p)| positions(p)).collect();
    // The goal of the plan the run ended on (every plan has the run's goal as its last node).
    let goal = *followed_xy
        .last()
        .and_then(|p| p.last())
        .ok_or_else(|| missing(data, "the plan has no nodes"))?;
    let nominal_xy = followed_path(&followed_xy);
    let plan_length_m: f64 = nominal_xy.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let sample_count = plan_length_m / options.spacing_m + nominal_xy.len() as f64;
    // NaN (a NaN plan length) fails this comparison too.
    if sample_count.is_nan() || sample_count > MAX_NOMINAL_SAMPLES as f64 {
        return Err(missing(
            data,
            format!(
                "resampling the {plan_length_m:.3e} m plan every {} m would take {sample_count:.3e} samples, over the limit of {MAX_NOMINAL_SAMPLES}: use a larger spacing",
                options.spacing_m
            ),
        ));
    }
    let samples: Vec<NominalSample> = sample_path(&nominal_xy, options.spacing_m);
    let ref_xy: Vec<Point2<f64>> = reference.trajectory.iter().map(|p| p.position()).collect();
    let cross_track_m = cross_track_errors(&samples, &ref_xy)
        .ok_or_else(|| missing(data, "the reference trajectory is empty"))?;
    let cross_track = ErrorStats::of(&cross_track_m)
        .ok_or_else(|| missing(data, "cross-track errors are not finite"))?;
    let final_ref = reference
        .trajectory
        .last()
        .ok_or_else(|| missing(data, "the reference trajectory is empty"))?;
    let goal_error_m = (final_ref.position() - goal).norm();

    let online: Vec<TrajectoryPoint> = data
        .estimates
        .iter()
        .map(|e| TrajectoryPoint {
            stamp: e.stamp,
            map_from_robot: e.map_from_robot,
            covariance_body: Some(e.covariance_body),
        })
        .collect();
    let ground_truth: Vec<TrajectoryPoint> = data
        .ground_truth
        .iter()
        .map(|(stamp, p)| TrajectoryPoint {
            stamp: *stamp,
            map_from_robot: *p,
            covariance_body: None,
        })
        .collect();
    let true_xy: Vec<Point2<f64>> = ground_truth.iter().map(|p| p.position()).collect();
    let cross_track_true_m = cross_track_errors(&samples, &true_xy);
    let cross_track_true = cross_track_true_m.as_deref().and_then(ErrorStats::of);

    let start = plan.report.stamp;
    let terminal = data.executor.last();
    let end = terminal
        .map(|s| s.stamp)
        .into_iter()
        .chain(data.odometry.last().map(|o| o.sample.stamp))
        .max()
        .unwrap_or(start);
    let run_id = if data.metadata.run_id.is_empty() {
        data.path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    } else {
        data.metadata.run_id.clone()
    };
    let planner = if data.metadata.planner.is_empty() {
        plan.planner.clone()
    } else {
        data.metadata.planner.clone()
    };
    let xy = |p: &Point2<f64>| [p.x, p.y];
    Ok(RunAnalysis {
        log_path: data.path.clone(),
        run_id,
        planner,
        present_tag_ids: data.metadata.present_tag_ids.clone(),
        absent_tag_ids: data.metadata.absent_tag_ids.clone(),
        ignored_tag_ids: data.metadata.ignored_tag_ids.clone(),
        presence_known: data.metadata.presence_known,
        plan_node_ids: plan.report.node_ids.clone(),
        plan_xy_m: plan_xy.iter().map(xy).collect(),
        plans_followed: followed.len(),
        followed_plans: followed
            .iter()
            .zip(&followed_xy)
            .map(|((adopted, p), pts)| FollowedPlan {
                node_ids: p.report.node_ids.clone(),
                xy_m: pts.iter().map(xy).collect(),
                adopted_s: adopted.seconds_since(start).max(0.0),
            })
            .collect(),
        nominal_xy_m: nominal_xy.iter().map(xy).collect(),
        sample_arc_length_m: samples.iter().map(|s| s.arc_length_m).collect(),
        sample_xy_m: samples
            .iter()
            .map(|s| xy(&Point2::from(s.map_from_sample.translation.vector)))
            .collect(),
        reference: reference.kind,
        cross_track_m,
        cross_track,
        cross_track_true_m,
        cross_track_true,
        goal_xy_m: xy(&goal),
        goal_error_m,
        goal_error_online_m: online.last().map(|p| (p.position() - goal).norm()),
        goal_error_true_m: ground_truth.last().map(|p| (p.position() - goal).norm()),
        localisation_error_true_m: online.last().and_then(|e| {
            let t = at_stamp(&ground_truth, e.stamp)?;
            (t.stamp.seconds_since(e.stamp).abs() <= ASSOCIATION_MAX_DT_S)
                .then(|| (e.position() - t.position()).norm())
        }),
        goal_tolerance_m: goal_tolerance_from_config(&data.metadata.config_yaml),
        duration_s: end.seconds_since(start).max(0.0),
        final_state: terminal.map(|s| s.state.clone()),
        nees_online_vs_reference: mean_nees(&online, &reference.trajectory, ASSOCIATION_MAX_DT_S),
        nees_online_vs_truth: mean_nees(&online, &ground_truth, ASSOCIATION_MAX_DT_S),
        ape_online_vs_reference: ape(&online, &reference.trajectory, ASSOCIATION_MAX_DT_S),
        rpe_online_vs_reference: rpe(
            &online,
            &reference.trajectory,
            ASSOCIATION_MAX_DT_S,
            options.rpe_delta_frames,
        ),
        ape_online_vs_truth: (!ground_truth.is_empty())
            .then(|| ape(&online, &ground_truth, ASSOCIATION_MAX_DT_S)),
        rpe_online_vs_truth: (!ground_truth.is_empty()).then(|| {
            rpe(
                &online,
                &ground_truth,
                ASSOCIATION_MAX_DT_S,
                options.rpe_delta_frames,
            )
        }),
        nees_series_vs_reference: nees_series(&online, &reference.trajectory, ASSOCIATION_MAX_DT_S),
        nees_series_vs_truth: (!ground_truth.is_empty())
            .then(|| nees_series(&online, &ground_truth, ASSOCIATION_MAX_DT_S)),
        nees_series_reference_vs_truth: (!ground_truth.is_empty())
            .then(|| nees_series(&reference.trajectory, &ground_truth, ASSOCIATION_MAX_DT_S)),
        nis: nis_series(&reference.nis),
        detections: data.detections.len(),
        detections_masked: data.detections.iter().filter(|d| d.masked).count(),
        detections_used_offline: reference.detections_used,
        truncated: data.truncated.clone(),
        damaged: data.damaged.iter().map(|d| d.to_string()).collect(),
        online,
        reference_trajectory: reference.trajectory,
        ground_truth,
    })
}

/// Groups runs by planner (in first-appearance order) and aggregates them.
pub fn summarize(runs: &[RunAnalysis], spacing_m: f64) -> Vec<PlannerSummary> {
    let mut order: Vec<String> = Vec::new();
    for r in runs {
        if !order.contains(&r.planner) {
            order.push(r.planner.clone());
        }
    }
    let spacing = if spacing_m > 0.0 { spacing_m } else { 1.0 };
    order
        .into_iter()
        .map(|planner| {
            let mine: Vec<&RunAnalysis> = runs.iter().filter(|r| r.planner == planner).collect();
            let goal_errors_m: Vec<f64> = mine.iter().map(|r| r.goal_error_m).collect();
            let (gm, gs) = mean_std(&goal_errors_m);
            let pooled: Vec<f64> = mine
                .iter()
                .flat_map(|r| r.cross_track_m.iter().copied())
                .collect();
            let durations: Vec<f64> = mine.iter().map(|r| r.duration_s).collect();
            let mut bins: BTreeMap<i64, Vec<f64>> = BTreeMap::new();
            for r in &mine {
                for (s, e) in r.sample_arc_length_m.iter().zip(&r.cross_track_m) {
                    bins.entry((s / spacing).round() as i64)
                        .or_default()
                        .push(*e);
                }
            }
            let mut band_arc_length_m = Vec::new();
            let mut band_mean_m = Vec::new();
            let mut band_std_m = Vec::new();
            for (k, v) in &bins {
                let (m, s) = mean_std(v);
                band_arc_length_m.push(*k as f64 * spacing);
                band_mean_m.push(m);
                band_std_m.push(s);
            }
            let true_errors: Vec<f64> = mine.iter().filter_map(|r| r.goal_error_true_m).collect();
            let (tm, ts) = mean_std(&true_errors);
            PlannerSummary {
                planner,
                runs: mine.len(),
                goal_error_mean_m: gm,
                goal_error_std_m: gs,
                goal_errors_m,
                cross_track: ErrorStats::of(&pooled),
                duration_mean_s: mean_std(&durations).0,
                band_arc_length_m,
                band_mean_m,
                band_std_m,
                goal_error_true_mean_m: (!true_errors.is_empty()).then_some(tm),
                goal_error_true_std_m: (!true_errors.is_empty()).then_some(ts),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_e2e;
