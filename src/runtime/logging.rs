//! The run log of `brule run`: a [`RunObserver`] that writes everything the pipeline sees into
//! one MCAP file ([`crate::runlog::RunLog`]), and the [`RunMetadata`] that lets `brule analyze`
//! re-run the estimator offline.
//!
//! In: the pipeline's observer calls (odometry, detections with masked flags, estimates, the
//! plan, commands with the executor state, run events) and, in simulation, the true pose.
//! Out: the file. The log is shared between the observer (moved into the pipeline) and the
//! caller, who closes it once the run ends, so the file is finished even when the run fails.
//! A write error never stops the robot: the first one is kept and reported at close, and
//! logging stops (a half-written message would make the rest unreadable).

use std::path::Path;
use std::sync::Arc;

use parking_lot::Mutex;

use crate::estimation::{EstimatorConfig, LandmarkEstimate, PriorMap};
use crate::execution::ExecState;
use crate::execution::watchdog::Staleness;
use crate::map::{GroupKind, Map};
use crate::msgs::std_msgs::StringMsg;
use crate::runlog::diagnostics::LogDiagnostics;
use crate::runlog::{
    ExecutorStateRecord, LandmarkInfo, LogSummary, RunLog, RunLogError, RunLogOptions, RunMetadata,
    WatchdogRecord, topics,
};
use crate::runtime::{Record, RunEvent, RunEventKind, RunObserver};
use crate::sensors::sim::TruthHandle;
use crate::sensors::{DetectionReport, OdometryReading, VelocityCommand};
use crate::types::Stamp;

/// Everything the metadata of one run is built from.
pub struct MetadataInputs<'a> {
    /// Unique within a trial, e.g. `brule-present206-r0`.
    pub run_id: &'a str,
    /// `brule`, `brule-e`, `brm-optimistic`.
    pub planner: &'a str,
    /// The launch config file.
    pub config_path: &'a Path,
    /// The map.
    pub map: &'a Map,
    /// Tags physically present in the world.
    pub present_ids: &'a [u32],
    /// Tags the online estimator ignores.
    pub masked_ids: &'a [u32],
    /// Seeds by role.
    pub seeds: &'a [(&'a str, u64)],
    /// Goal, map frame, m.
    pub goal_xy_m: [f64; 2],
    /// The estimator's configuration and prior (for the offline re-estimate).
    pub estimator: &'a EstimatorConfig,
    /// See `estimator`.
    pub prior: &'a PriorMap,
}

/// The log's metadata. Unreadable config or map text is stored as an explanation, not an
/// error: the run itself has already loaded both.
pub fn run_metadata(m: &MetadataInputs) -> RunMetadata {
    let read = |p: &Path| {
        std::fs::read_to_string(p)
            .unwrap_or_else(|e| format!("# could not read {}: {e}", p.display()))
    };
    let mut meta = RunMetadata::new(m.run_id, m.planner);
    meta.config_path = m.config_path.display().to_string();
    meta.config_yaml = read(m.config_path);
    meta.map_path = m.map.file().display().to_string();
    meta.map_yaml = read(m.map.file());
    meta.lepd = lepd_summary(m.map);
    meta.present_tag_ids = m.present_ids.to_vec();
    meta.absent_tag_ids = m
        .map
        .landmarks()
        .iter()
        .map(|l| l.id)
        .filter(|id| !m.present_ids.contains(id))
        .collect();
    meta.ignored_tag_ids = m.masked_ids.to_vec();
    meta.seeds = m.seeds.iter().map(|(k, v)| (k.to_string(), *v)).collect();
    meta.landmarks = m
        .map
        .landmarks()
        .iter()
        .map(|l| LandmarkInfo {
            tag_id: l.id,
            x_m: l.position.x,
            y_m: l.position.y,
            present: m.present_ids.contains(&l.id),
        })
        .collect();
    meta.goal_xy_m = Some(m.goal_xy_m);
    meta.estimator = serde_json::to_value(m.estimator).unwrap_or(serde_json::Value::Null);
    meta.prior = serde_json::to_value(m.prior).unwrap_or(serde_json::Value::Null);
    meta
}

/// The map's LEPD in one line: each group's kind and member tag ids, e.g.
/// `mutex[206, 209]; independent[3: 0.9, 4: 0.5]`; landmarks in no group are always present.
pub fn lepd_summary(map: &Map) -> String {
    let id = |i: &crate::lepd::LandmarkIndex| {
        map.id_of_index(*i)
            .map_or_else(|| format!("#{i:?}"), |id| id.to_string())
    };
    let groups: Vec<String> = map
        .groups()
        .iter()
        .map(|g| {
            let members: Vec<String> = match &g.kind {
                GroupKind::Independent { p_present } => g
                    .members
                    .iter()
                    .zip(p_present)
                    .map(|(m, p)| format!("{}: {p}", id(m)))
                    .collect(),
                _ => g.members.iter().map(id).collect(),
            };
            let params = match &g.kind {
                GroupKind::Latent {
                    p_no_landmarks,
                    p_present_given_any,
                } => format!(
                    " (p_no_landmarks {p_no_landmarks}, p_present_given_any {p_present_given_any})"
                ),
                GroupKind::Table { rows } => format!(" ({} rows)", rows.len()),
                _ => String::new(),
            };
            format!("{}[{}]{params}", g.kind.name(), members.join(", "))
        })
        .collect();
    if groups.is_empty() {
        "every landmark always present".into()
    } else {
        groups.join("; ")
    }
}

struct LogState {
    log: Option<RunLog>,
    error: Option<RunLogError>,
    progress: Progress,
}

/// What the executor-state records and `/diagnostics` need to remember between calls.
#[derive(Default)]
struct Progress {
    last_state: Option<ExecState>,
    plan_nodes: usize,
    diagnostics: LogDiagnostics,
}

/// A run log shared by the pipeline's observer and the caller that closes it.
#[derive(Clone)]
pub struct SharedLog {
    state: Arc<Mutex<LogState>>,
}

impl SharedLog {
    /// Creates the file and writes the metadata; `log_images` also keeps every raw frame
    /// (large: off by default).
    pub fn create(
        path: &Path,
        metadata: &RunMetadata,
        log_images: bool,
    ) -> Result<Self, RunLogError> {
        let options = RunLogOptions {
            log_images,
            rosbag2: true,
            ..RunLogOptions::default()
        };
        let log = RunLog::create_with(path, metadata, options)?;
        Ok(Self {
            state: Arc::new(Mutex::new(LogState {
                log: Some(log),
                error: None,
                progress: Progress::default(),
            })),
        })
    }

    /// The observer that writes into this log.
    pub fn observer(&self) -> LogObserver {
        LogObserver { log: self.clone() }
    }

    fn with(&self, f: impl FnOnce(&mut RunLog, &mut Progress) -> Result<(), RunLogError>) {
        let mut s = self.state.lock();
        let LogState {
            log,
            error,
            progress,
        } = &mut *s;
        if error.is_some() {
            return;
        }
        if let Some(l) = log.as_mut()
            && let Err(e) = f(l, progress)
        {
            tracing::error!("run log: {e}; logging stops here");
            *error = Some(e);
        }
    }

    /// Finishes the file. Returns what was written, or the first write error of the run.
    pub fn close(&self) -> Result<LogSummary, RunLogError> {
        let mut s = self.state.lock();
        let log = s.log.take();
        let closed = log.map(RunLog::close);
        match (s.error.take(), closed) {
            (Some(e), _) => Err(e),
            (None, Some(r)) => r,
            (None, None) => Err(RunLogError::Io {
                path: Default::default(),
                what: "closing the run log",
                source: std::io::Error::other("the log was already closed"),
            }),
        }
    }
}

/// Writes every observer call into a [`SharedLog`].
pub struct LogObserver {
    log: SharedLog,
}

fn state_name(s: ExecState) -> (&'static str, Option<usize>) {
    match s {
        ExecState::Following { target } => ("following", Some(target)),
        ExecState::Holding => ("holding", None),
        ExecState::Settling => ("settling", None),
        ExecState::Succeeded => ("succeeded", None),
        ExecState::Aborted => ("aborted", None),
        ExecState::Cancelled => ("cancelled", None),
    }
}

impl RunObserver for LogObserver {
    fn record(&mut self, record: &Record) {
        match record {
            Record::Event(e) => self.event(e),
            Record::Odometry(r, accepted) => self.odometry(r, *accepted),
            Record::Detections(d) => self.detections(d),
            Record::Estimate(e) => self.log.with(|l, p| {
                p.diagnostics.estimate();
                l.log_estimate(e)
            }),
            Record::Landmarks(stamp, landmarks) => self.landmarks(*stamp, landmarks),
            Record::Plan(p) => self.log.with(|l, progress| {
                progress.plan_nodes = p.node_ids.len();
                l.log_plan(p, None)
            }),
            Record::Command(c, s) => self.command(c, *s),
            Record::Frame(frame) => self.log.with(|l, _| l.log_image(frame).map(|_| ())),
            Record::GroundTruth(stamp, map_from_robot) => self
                .log
                .with(|l, _| l.log_ground_truth(*stamp, map_from_robot)),
        }
    }
}

impl LogObserver {
    fn event(&mut self, e: &RunEvent) {
        match e.kind {
            RunEventKind::WatchdogTripped => self.log.with(|_, p| {
                p.diagnostics.watchdog(Some(&e.message));
                Ok(())
            }),
            RunEventKind::WatchdogCleared => self.log.with(|_, p| {
                p.diagnostics.watchdog(None);
                Ok(())
            }),
            RunEventKind::NoiseModel => self.log.with(|_, p| {
                p.diagnostics.noise_model(&e.message);
                Ok(())
            }),
            _ => {}
        }
        let text_topic = match e.kind {
            RunEventKind::Presence => Some(topics::PRESENCE),
            RunEventKind::Replan => Some(topics::REPLAN),
            _ => None,
        };
        if let Some(topic) = text_topic {
            let msg = StringMsg {
                data: e.message.clone(),
            };
            self.log.with(|l, _| l.write(topic, e.stamp, &msg));
            return;
        }
        let source_kind = match e.kind {
            // The watchdog watches from the start: said once, so every log has the topic.
            RunEventKind::Started => Some(("watchdog", "armed")),
            RunEventKind::WatchdogTripped => Some(("watchdog", "stale")),
            RunEventKind::WatchdogCleared => Some(("watchdog", "resumed")),
            RunEventKind::InputRejected => Some(("input", "invalid")),
            RunEventKind::Aborted => Some(("executor", "abort")),
            RunEventKind::Cancelled => Some(("operator", "cancel")),
            _ => None,
        };
        let Some((source, kind)) = source_kind else {
            return;
        };
        let fault = e.faults.first();
        let record = WatchdogRecord {
            stamp: e.stamp,
            source: fault.map_or_else(|| source.to_string(), |f| f.input.to_string()),
            kind: kind.into(),
            age_s: fault.and_then(|f| match f.staleness {
                Staleness::TooOld { age_s, .. } => Some(age_s),
                _ => None,
            }),
            detail: e.message.clone(),
        };
        self.log.with(|l, _| l.log_event(&record));
    }
    fn odometry(&mut self, r: &OdometryReading, accepted: bool) {
        self.log.with(|l, p| {
            l.log_odometry(r)?;
            p.diagnostics.odometry(accepted);
            // Odometry is the steady stream: `/diagnostics` is paced by its stamps.
            match p.diagnostics.due(r.sample.stamp) {
                Some(d) => l.log_diagnostics(&d),
                None => Ok(()),
            }
        });
    }
    fn detections(&mut self, d: &[DetectionReport]) {
        if !d.is_empty() {
            self.log.with(|l, p| {
                p.diagnostics.detections(d);
                l.log_detections(d)
            });
        }
    }
    fn landmarks(&mut self, stamp: Stamp, landmarks: &[LandmarkEstimate]) {
        let rows: Vec<_> = landmarks
            .iter()
            .map(|l| (l.tag_id, l.position_m, l.covariance_m2))
            .collect();
        self.log.with(|l, _| l.log_landmarks(stamp, &rows));
    }
    fn command(&mut self, c: &VelocityCommand, s: ExecState) {
        self.log.with(|l, progress| {
            l.log_command(c)?;
            if progress.last_state != Some(s) {
                progress.last_state = Some(s);
                let (name, target) = state_name(s);
                l.log_executor_state(&ExecutorStateRecord {
                    stamp: c.stamp,
                    state: name.into(),
                    target_index: target,
                    plan_node_count: progress.plan_nodes,
                    distance_to_target_m: None,
                    heading_error_rad: None,
                    detail: String::new(),
                })?;
            }
            Ok(())
        });
    }
}

/// Passes every record on to `inner` and, after each estimate, the simulation's true pose
/// (sampled at the estimate rate, stamped with the simulation's own time).
pub struct TruthTap {
    inner: Box<dyn RunObserver>,
    truth: TruthHandle,
    last: Option<Stamp>,
}

impl TruthTap {
    /// Taps `truth` for `inner`.
    pub fn new(inner: Box<dyn RunObserver>, truth: TruthHandle) -> Self {
        Self {
            inner,
            truth,
            last: None,
        }
    }
}

impl RunObserver for TruthTap {
    fn record(&mut self, record: &Record) {
        self.inner.record(record);
        if let Record::Estimate(_) = record {
            let t = self.truth.get();
            if self.last.is_none_or(|last| t.stamp > last) {
                self.last = Some(t.stamp);
                self.inner
                    .record(&Record::GroundTruth(t.stamp, t.world_from_robot));
            }
        }
    }
}
