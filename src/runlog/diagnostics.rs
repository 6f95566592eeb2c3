//! `/diagnostics` in a run log: what a ROS 2 user expects there (a `diagnostic_msgs/
//! DiagnosticArray` once a second), made from what the log already receives, so every log has
//! it, simulated or on a robot, whatever the live telemetry did.
//!
//! Three statuses, named as the live node names its own (`brule/...`):
//! - `brule/watchdog`: OK while the robot may move, ERROR while the watchdog holds it (the
//!   message says why); values: `trips` so far.
//! - `brule/estimator`: odometry readings received and refused, estimates; WARN once a
//!   reading was refused, or while the noise-model check says the model does not fit
//!   (`noise_model`: the last verdict of `estimation::consistency`).
//! - `brule/detector`: detections used and masked (ignored by the online estimator), per
//!   camera, and the tags seen so far.
//!
//! Counts are cumulative over the run. A message is due when [`DIAGNOSTICS_PERIOD_S`] of run
//! time has passed since the previous one (the first with the first record), so a simulated
//! run's log has the same messages at the same stamps on any machine.
//!
//! In: the run's records, in the order the log receives them. Out: [`DiagnosticArray`]s.

use std::collections::{BTreeMap, BTreeSet};

use crate::msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use crate::msgs::std_msgs::Header;
use crate::sensors::DetectionReport;
use crate::types::Stamp;

/// Run time between two `/diagnostics` messages in a log, s (the usual 1 Hz of ROS 2
/// diagnostics).
pub const DIAGNOSTICS_PERIOD_S: f64 = 1.0;

/// The counts behind a log's `/diagnostics`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LogDiagnostics {
    next_due: Option<Stamp>,
    held: Option<String>,
    noise_model: Option<String>,
    trips: u64,
    odometry_received: u64,
    odometry_refused: u64,
    estimates: u64,
    detections: u64,
    masked: u64,
    per_camera: BTreeMap<usize, u64>,
    tags_seen: BTreeSet<u32>,
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.to_string(),
        value: value.to_string(),
    }
}

impl LogDiagnostics {
    /// An odometry reading, and whether the estimator took it.
    pub fn odometry(&mut self, accepted: bool) {
        self.odometry_received += 1;
        if !accepted {
            self.odometry_refused += 1;
        }
    }

    /// The detections of one frame.
    pub fn detections(&mut self, detections: &[DetectionReport]) {
        for d in detections {
            self.detections += 1;
            if d.masked {
                self.masked += 1;
            }
            *self.per_camera.entry(d.observation.camera).or_default() += 1;
            self.tags_seen.insert(d.observation.tag_id);
        }
    }

    /// A new estimate.
    pub fn estimate(&mut self) {
        self.estimates += 1;
    }

    /// The noise-model check's latest verdict (an event's words, see
    /// [`crate::estimation::consistency`]).
    pub fn noise_model(&mut self, verdict: &str) {
        self.noise_model = Some(verdict.to_string());
    }

    /// The watchdog held the robot (`Some(why)`) or let it go (`None`).
    pub fn watchdog(&mut self, held: Option<&str>) {
        if held.is_some() && self.held.is_none() {
            self.trips += 1;
        }
        self.held = held.map(str::to_string);
    }

    /// The message due at `now`, if any (see the module doc).
    pub fn due(&mut self, now: Stamp) -> Option<DiagnosticArray> {
        if self.next_due.is_some_and(|t| now < t) {
            return None;
        }
        self.next_due = Some(now.plus_secs(DIAGNOSTICS_PERIOD_S));
        Some(self.array(now))
    }

    /// The three statuses as they stand, stamped `now`.
    pub fn array(&self, now: Stamp) -> DiagnosticArray {
        let watchdog = DiagnosticStatus {
            level: if self.held.is_some() {
                DiagnosticStatus::ERROR
            } else {
                DiagnosticStatus::OK
            },
            name: "brule/watchdog".into(),
            message: match &self.held {
                Some(why) => format!("holding the robot: {why}"),
                None => "ok".into(),
            },
            hardware_id: String::new(),
            values: vec![kv("trips", self.trips)],
        };
        let misfit = self
            .noise_model
            .as_deref()
            .is_some_and(|m| m.contains(crate::estimation::consistency::MISFIT_WORDS));
        let mut values = vec![
            kv("odometry_received", self.odometry_received),
            kv("odometry_refused", self.odometry_refused),
            kv("estimates", self.estimates),
        ];
        if let Some(m) = &self.noise_model {
            values.push(kv("noise_model", m));
        }
        let estimator = DiagnosticStatus {
            level: if self.odometry_refused > 0 || misfit {
                DiagnosticStatus::WARN
            } else {
                DiagnosticStatus::OK
            },
            name: "brule/estimator".into(),
            message: format!(
                "{} odometry readings ({} refused), {} estimates",
                self.odometry_received, self.odometry_refused, self.estimates
            ),
            hardware_id: String::new(),
            values,
        };
        let tags: Vec<String> = self.tags_seen.iter().map(u32::to_string).collect();
        let mut values = vec![
            kv("detections", self.detections),
            kv("detections_masked", self.masked),
            kv("tags_seen", tags.join(" ")),
        ];
        values.extend(
            self.per_camera
                .iter()
                .map(|(cam, n)| kv(&format!("camera{cam}_detections"), n)),
        );
        let detector = DiagnosticStatus {
            level: DiagnosticStatus::OK,
            name: "brule/detector".into(),
            message: format!(
                "{} detections ({} masked) of {} tags",
                self.detections,
                self.masked,
                self.tags_seen.len()
            ),
            hardware_id: String::new(),
            values,
        };
        DiagnosticArray {
            header: Header::new(now, ""),
            status: vec![watchdog, estimator, detector],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::RangeBearing;

    fn det(camera: usize, id: u32, masked: bool) -> DetectionReport {
        DetectionReport {
            observation: RangeBearing {
                stamp: Stamp::default(),
                camera,
                tag_id: id,
                range_m: 1.0,
                bearing_rad: 0.0,
                covariance: nalgebra::Matrix2::identity() * 0.01,
            },
            masked,
        }
    }

    #[test]
    fn one_message_per_period_with_cumulative_counts_and_the_watchdog_state() {
        let mut d = LogDiagnostics::default();
        let t0 = Stamp::from_secs_f64(100.0);
        d.odometry(true);
        assert!(
            d.due(t0).is_some(),
            "the first record makes the first message"
        );
        d.odometry(false);
        d.estimate();
        d.detections(&[det(0, 206, false), det(1, 209, true), det(1, 206, false)]);
        assert!(d.due(t0.plus_secs(0.5)).is_none());
        d.watchdog(Some("odometry 0.7 s old"));
        let m = d.due(t0.plus_secs(1.0)).expect("a period passed");
        assert_eq!(m.header.stamp, t0.plus_secs(1.0).into());
        let by = |n: &str| m.status.iter().find(|s| s.name == n).unwrap().clone();
        let w = by("brule/watchdog");
        assert_eq!(w.level, DiagnosticStatus::ERROR);
        assert!(w.message.contains("odometry 0.7 s old"), "{}", w.message);
        let e = by("brule/estimator");
        assert_eq!(e.level, DiagnosticStatus::WARN);
        assert_eq!(e.message, "2 odometry readings (1 refused), 1 estimates");
        let det = by("brule/detector");
        assert_eq!(det.message, "3 detections (1 masked) of 2 tags");
        assert!(det.values.contains(&kv("camera1_detections", 2)));
        assert!(det.values.contains(&kv("tags_seen", "206 209")));
        d.watchdog(None);
        d.watchdog(Some("camera 0 silent"));
        let m = d.array(t0.plus_secs(2.0));
        assert_eq!(m.status[0].values, vec![kv("trips", 2)]);
    }
}
