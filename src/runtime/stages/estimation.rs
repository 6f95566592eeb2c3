//! Estimation: feeds odometry and each frame's detections to the [`StateEstimator`] and
//! publishes the estimate (a `watch`: the executor always reads the latest, never a queue of
//! old ones). Marks odometry and the estimate fresh for the watchdog.
//!
//! Order: under a simulated clock the stage collects every input of the current instant
//! (until no other work is in flight: [`Clock::quiescent`](crate::sensors::Clock::quiescent))
//! and feeds them sorted by (stamp, source: odometry first, then cameras by index), so a
//! seeded run gives the same estimates whatever the machine's load or tokio's task order.
//! Under wall time each input is fed as it arrives.
//!
//! Every range/bearing update's NIS goes to a [`NisMonitor`]: when its verdict changes (two
//! windows in a row outside the 95 % interval of a model that fits, or back inside), a
//! `NoiseModel` event says so (a warning: "the noise model does not fit this robot"), and a `estimator/consistency` health line goes out on the
//! live `/diagnostics` at most once a second of run time. Its final state is in the summary.
//!
//! With a [`PresenceTracker`] (replanning on observed presence), every frame's detections and
//! the estimate after them also go to the tracker; each declaration it makes is an event and a
//! record, and the declarations so far are published on a `watch` for the execution stage
//! (before the frame's hold is dropped, so a simulated tick sees them at the same instant).

use std::sync::Arc;

use tokio::sync::{mpsc, watch};

use super::context::StageContext;
use super::messages::Held;
use super::messages::Record;
use crate::estimation::consistency::DEFAULT_NIS_WINDOW;
use crate::estimation::{
    Declaration, EstimatorCounts, NisMonitor, NisStatus, NisVerdict, PresenceTracker, RejectReason,
    StateEstimator,
};
use crate::lepd::Lepd;
use crate::runtime::RunEventKind;
use crate::sensors::{EstimateReport, HealthLevel, HealthReport, OdometryReading};
use crate::types::{RangeBearing, Stamp};

/// An input of the estimator.
#[derive(Clone, Debug)]
pub enum EstimationInput {
    /// An odometry reading (not validated yet: the estimator does that).
    Odometry(OdometryReading),
    /// The observations of one frame (possibly none: the frame is also a heartbeat).
    Detections {
        /// The camera's index.
        camera: usize,
        /// The frame's stamp.
        stamp: Stamp,
        /// Body-frame range and bearing of each tag seen.
        observations: Vec<RangeBearing>,
    },
}

impl EstimationInput {
    /// The deterministic order of inputs of one instant: by stamp, then odometry before the
    /// cameras, cameras by index.
    fn order_key(&self) -> (Stamp, usize) {
        match self {
            EstimationInput::Odometry(r) => (r.sample.stamp, 0),
            EstimationInput::Detections { camera, stamp, .. } => (*stamp, camera.saturating_add(1)),
        }
    }
}

/// What presence inference has declared so far (the execution stage asks for a replan when
/// `declarations` grows).
#[derive(Clone, Debug)]
pub struct PresenceFacts {
    /// Every declaration, in order.
    pub declarations: Vec<Declaration>,
    /// The map's LEPD conditioned on all of them.
    pub lepd: Arc<dyn Lepd>,
}

/// The estimation stage.
pub struct Estimation {
    estimator: Box<dyn StateEstimator>,
    /// Odometry refusals in a row (the first of a burst becomes an event; all are counted).
    rejected_burst: u64,
    presence: Option<(PresenceTracker, watch::Sender<Option<PresenceFacts>>)>,
    /// When the landmark estimates are next recorded.
    landmarks: super::recorder::Periodic,
    /// Does the noise model fit? (windowed NIS)
    nis: NisMonitor,
    /// When the consistency health line is next published.
    nis_health: super::recorder::Periodic,
}

/// What the estimation stage hands back at the end.
#[derive(Clone, Debug, Default)]
pub struct EstimationReport {
    /// The estimator's counts.
    pub counts: EstimatorCounts,
    /// The noise-model check at the end (`None`: no update was made).
    pub consistency: Option<NisStatus>,
}

impl Estimation {
    /// Drives `estimator`.
    pub fn new(estimator: Box<dyn StateEstimator>) -> Self {
        Self {
            estimator,
            rejected_burst: 0,
            presence: None,
            landmarks: super::recorder::Periodic::new(super::recorder::LANDMARKS_PERIOD_S),
            nis: NisMonitor::new(DEFAULT_NIS_WINDOW),
            nis_health: super::recorder::Periodic::new(1.0),
        }
    }

    /// Also infers presence with `tracker`, publishing its declarations on `facts`.
    pub fn with_presence(
        mut self,
        tracker: PresenceTracker,
        facts: watch::Sender<Option<PresenceFacts>>,
    ) -> Self {
        self.presence = Some((tracker, facts));
        self
    }

    /// Runs until every input stage is gone; returns the estimator's counts and the
    /// noise-model check.
    pub async fn run(
        mut self,
        mut input: mpsc::Receiver<Held<EstimationInput>>,
        output: watch::Sender<Option<EstimateReport>>,
        ctx: StageContext,
    ) -> EstimationReport {
        let simulated = ctx.clock().is_simulated();
        let mut batch: Vec<Held<EstimationInput>> = Vec::new();
        loop {
            if batch.is_empty() {
                match input.recv().await {
                    Some(m) => batch.push(m),
                    None => break,
                }
            }
            if simulated {
                // Take in everything of this instant: a message on its way holds the clock,
                // so quiescence with only our own holds alive means nothing more is coming.
                let quiet = ctx.clock().quiescent(batch.len());
                tokio::pin!(quiet);
                loop {
                    tokio::select! {
                        biased;
                        m = input.recv() => match m {
                            Some(m) => batch.push(m),
                            None => break,
                        },
                        () = &mut quiet => break,
                    }
                    quiet.set(ctx.clock().quiescent(batch.len()));
                }
                // Stable: inputs with equal keys keep their arrival order (one frame per
                // camera and instant, so this does not happen in a simulation).
                batch.sort_by_key(|m| m.value.order_key());
            }
            for Held { value, hold } in batch.drain(..) {
                self.feed(value, &output, &ctx);
                drop(hold);
            }
        }
        let status = self.nis.status();
        EstimationReport {
            counts: self.estimator.counts(),
            consistency: (status.samples > 0).then_some(status),
        }
    }

    /// Feeds the NIS of the updates just made to the monitor; reports a change of verdict as
    /// an event and the status as live health (at most once a second of run time).
    fn check_noise_model(&mut self, nis: Vec<f64>, ctx: &StageContext) {
        if nis.is_empty() {
            return;
        }
        let mut changed = false;
        for v in nis {
            changed |= self.nis.push(v);
        }
        let status = self.nis.status();
        let now = ctx.now();
        if changed {
            ctx.event(
                now,
                RunEventKind::NoiseModel,
                format!("estimator: {status}"),
                None,
                Vec::new(),
            );
        }
        if self.nis_health.due(now) {
            let level = match status.verdict {
                NisVerdict::Consistent | NisVerdict::Unknown | NisVerdict::Suspect => {
                    HealthLevel::Ok
                }
                NisVerdict::Overconfident | NisVerdict::Underconfident => HealthLevel::Warn,
            };
            let report = HealthReport {
                stamp: now,
                name: "estimator/consistency".into(),
                level,
                message: status.to_string(),
            };
            ctx.publish(|t| t.publish_health(&[report]));
        }
    }

    fn feed(
        &mut self,
        input: EstimationInput,
        output: &watch::Sender<Option<EstimateReport>>,
        ctx: &StageContext,
    ) {
        let mut frame = None;
        match input {
            EstimationInput::Odometry(reading) => {
                let result = self.estimator.push_odometry(&reading);
                let stamp = reading.sample.stamp;
                ctx.record(Record::Odometry(reading, result.is_ok()));
                match result {
                    Ok(()) => {
                        self.rejected_burst = 0;
                        ctx.update_stamps(|s| s.odometry = Some(stamp));
                    }
                    Err(why) => {
                        self.rejected_burst += 1;
                        if self.rejected_burst == 1 {
                            ctx.event(
                                ctx.now(),
                                RunEventKind::InputRejected,
                                format!("odometry rejected: {}", odometry_refusal(why)),
                                None,
                                Vec::new(),
                            );
                        }
                        return;
                    }
                }
            }
            EstimationInput::Detections {
                camera,
                stamp,
                observations,
            } => {
                if self.presence.is_some() {
                    frame = Some((camera, observations.clone()));
                }
                let reports = self.estimator.push_detections(camera, stamp, observations);
                if !reports.is_empty() {
                    ctx.publish(|t| t.publish_detections(&reports));
                    ctx.record(Record::Detections(reports));
                }
            }
        }
        let nis = self.estimator.advance(ctx.now());
        self.check_noise_model(nis, ctx);
        if let Some(e) = self.estimator.estimate() {
            let newer = output
                .borrow()
                .as_ref()
                .is_none_or(|old| e.stamp > old.stamp);
            if newer {
                ctx.update_stamps(|s| s.estimate = Some(e.stamp));
                ctx.publish(|t| t.publish_estimate(&e));
                ctx.record(Record::Estimate(e.clone()));
                if self.landmarks.due(e.stamp) {
                    ctx.record(Record::Landmarks(e.stamp, self.estimator.landmarks()));
                }
                output.send_replace(Some(e));
            }
        }
        if let (Some((camera, observations)), Some((tracker, facts))) =
            (frame, self.presence.as_mut())
            && let Some(e) = output.borrow().clone()
        {
            tracker.set_model_fits(!matches!(
                self.nis.status().verdict,
                NisVerdict::Overconfident | NisVerdict::Underconfident
            ));
            let declared =
                tracker.observe_frame(camera, &observations, &e.map_from_robot, &e.covariance_body);
            if !declared.is_empty() {
                for d in &declared {
                    ctx.event(
                        ctx.now(),
                        RunEventKind::Presence,
                        format!("presence: {d}"),
                        Some(e.clone()),
                        Vec::new(),
                    );
                }
                facts.send_replace(Some(PresenceFacts {
                    declarations: tracker.declarations().to_vec(),
                    lepd: Arc::clone(tracker.lepd()),
                }));
            }
        }
    }
}

/// The words of an odometry refusal in the run's events.
fn odometry_refusal(why: RejectReason) -> String {
    match why {
        RejectReason::NonFinite => "NaN/Inf".into(),
        RejectReason::TimeWentBackwards => "stamp not increasing (frozen or reordered)".into(),
        other => other.to_string(),
    }
}
