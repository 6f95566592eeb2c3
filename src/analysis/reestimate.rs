//! The offline re-estimate: the run's estimator, rebuilt from the configuration and prior map
//! stored in the log's metadata, re-run over the logged odometry and **every** detection (an
//! empty ignore list, so masked detections are used too). This is the paper's ground truth
//! for the real-robot runs (docs/REFERENCE.md, Robot side: the "gt_estimator" bags).
//!
//! Replay: odometry and detections are merged in stamp order (odometry first at equal stamps)
//! and fed to [`Estimator`](crate::estimation::Estimator). Offline, everything up to a stamp
//! is known once it is reached, so after the last input of each stamp every camera gets a
//! heartbeat at that stamp: the reorder buffer releases at once and nothing waits for its timeout. The
//! estimate is recorded whenever the filter time advances; the smoothed variant runs
//! Rauch-Tung-Striebel over the recorded steps.

use crate::analysis::{AnalysisError, Reference, ReferenceKind, TrajectoryPoint};
use crate::estimation::{
    Estimator, EstimatorConfig, Event, Outcome, PriorMap, StateSnapshot, smooth_rts,
};
use crate::runlog::RunLogData;
use crate::types::Stamp;

fn err(data: &RunLogData, message: impl Into<String>) -> AnalysisError {
    AnalysisError::Reestimate {
        path: data.path.clone(),
        message: message.into(),
    }
}

/// The estimator configuration and prior stored in the log's metadata.
pub fn estimator_from_metadata(
    data: &RunLogData,
) -> Result<(EstimatorConfig, PriorMap), AnalysisError> {
    if data.metadata.estimator.is_null() || data.metadata.prior.is_null() {
        return Err(AnalysisError::Missing {
            path: data.path.clone(),
            what: "the run metadata has no estimator config or prior map (fields `estimator`, \
                   `prior`): the log cannot be re-estimated"
                .into(),
        });
    }
    let config: EstimatorConfig = serde_json::from_value(data.metadata.estimator.clone())
        .map_err(|e| err(data, format!("metadata `estimator`: {e}")))?;
    let prior: PriorMap = serde_json::from_value(data.metadata.prior.clone())
        .map_err(|e| err(data, format!("metadata `prior`: {e}")))?;
    Ok((config, prior))
}

/// Re-runs the estimator over the log with an empty ignore list; `smooth` also RTS-smooths.
pub fn reestimate(data: &RunLogData, smooth: bool) -> Result<Reference, AnalysisError> {
    let (config, prior) = estimator_from_metadata(data)?;
    reestimate_with(data, config, &prior, smooth)
}

/// [`reestimate`] with another estimator configuration than the logged one (the noise
/// calibration replays a log under candidate noise values).
pub fn reestimate_with(
    data: &RunLogData,
    mut config: EstimatorConfig,
    prior: &PriorMap,
    smooth: bool,
) -> Result<Reference, AnalysisError> {
    config.record_steps = smooth;
    let num_cameras = config.num_cameras;
    let mut est = Estimator::new(config, prior).map_err(|e| err(data, e.to_string()))?;
    est.set_masked(std::iter::empty());

    enum Input<'a> {
        Odometry(&'a crate::sensors::OdometryReading),
        Detection(&'a crate::sensors::DetectionReport),
    }
    let mut inputs: Vec<(Stamp, u8, Input)> = data
        .odometry
        .iter()
        .map(|o| (o.sample.stamp, 0u8, Input::Odometry(o)))
        .chain(
            data.detections
                .iter()
                .map(|d| (d.observation.stamp, 1u8, Input::Detection(d))),
        )
        .collect();
    inputs.sort_by_key(|(stamp, kind, _)| (*stamp, *kind));

    let mut trajectory: Vec<TrajectoryPoint> = Vec::new();
    let mut used = 0usize;
    let record = |est: &Estimator, trajectory: &mut Vec<TrajectoryPoint>| {
        if let Some(e) = est.estimate()
            && trajectory.last().is_none_or(|p| p.stamp < e.stamp)
        {
            trajectory.push(TrajectoryPoint {
                stamp: e.stamp,
                map_from_robot: e.map_from_robot,
                covariance_body: Some(e.robot_covariance),
            });
        }
    };
    // Each update's NIS, with the detection's stamp: the consistency check that needs no
    // truth (the same filter on the same inputs as online).
    let mut nis: Vec<(Stamp, f64)> = Vec::new();
    let mut log_likelihood = 0.0;
    let ln_2pi = (2.0 * std::f64::consts::PI).ln();
    let mut count_used = |events: &[Event]| {
        let before = nis.len();
        for e in events {
            if let Event::Observation(o) = e
                && let Outcome::Used(info) = &o.outcome
            {
                nis.push((o.observation.stamp, info.mahalanobis_sq));
                log_likelihood -=
                    0.5 * (info.innovation_log_det + info.mahalanobis_sq + 2.0 * ln_2pi);
            }
        }
        nis.len() - before
    };
    for (i, (stamp, _, input)) in inputs.iter().enumerate() {
        match input {
            // A refused input (NaN, backwards) is counted by the estimator; go on.
            Input::Odometry(o) => {
                let _ = est.push_odometry(o.sample.clone());
            }
            Input::Detection(d) => {
                let _ = est.push_observation(d.observation.clone());
            }
        }
        // Once every input of this stamp is in, everything up to it is known.
        let last_of_stamp = inputs.get(i + 1).is_none_or(|(next, _, _)| next > stamp);
        if last_of_stamp {
            for cam in 0..num_cameras {
                let _ = est.camera_heartbeat(cam, *stamp);
            }
            used += count_used(&est.advance(*stamp));
            record(&est, &mut trajectory);
        }
    }
    used += count_used(&est.flush());
    record(&est, &mut trajectory);
    if trajectory.is_empty() {
        return Err(err(
            data,
            "the estimator produced no estimate (no odometry?)",
        ));
    }
    if !smooth {
        return Ok(Reference {
            kind: ReferenceKind::Reestimate,
            trajectory,
            detections_used: used,
            nis,
            innovation_log_likelihood: log_likelihood,
        });
    }
    let nodes = est.recorded_steps();
    let smoothed: Vec<StateSnapshot> =
        smooth_rts(&nodes).map_err(|e| err(data, format!("smoothing: {e}")))?;
    let trajectory = nodes
        .iter()
        .zip(smoothed)
        .map(|(node, s)| TrajectoryPoint {
            stamp: node.stamp,
            map_from_robot: s.map_from_robot,
            covariance_body: Some(s.covariance.fixed_view::<3, 3>(0, 0).into_owned()),
        })
        .collect();
    Ok(Reference {
        kind: ReferenceKind::Smoothed,
        trajectory,
        detections_used: used,
        nis,
        innovation_log_likelihood: log_likelihood,
    })
}
