//! Detection (one per camera): turns each queued frame into range/bearing observations with
//! the camera's [`FrameDetector`] on tokio's blocking pool, and passes them (possibly none:
//! the frame is also the camera's heartbeat) to the estimation stage. A frame older than
//! `max_frame_age_s` by the time the detector is free is dropped and counted.

use tokio::sync::mpsc;

use super::context::StageContext;
use super::estimation::EstimationInput;
use super::messages::Held;
pub use crate::perception::frame_detector::{DetectError, DetectorCounts, FrameDetector};
use crate::sensors::Frame;

/// The detection stage of one camera.
pub struct Detection {
    camera: usize,
    detector: Box<dyn FrameDetector>,
    max_frame_age_s: f64,
}

/// What one detection stage did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DetectionStageReport {
    /// The camera's index.
    pub camera: usize,
    /// Frames dropped as late (older than `max_frame_age_s` when the detector was free).
    pub dropped_late: u64,
    /// Frames the detector failed on.
    pub errors: u64,
    /// Observations produced.
    pub detections: u64,
    /// The detector's own counters.
    pub detector: DetectorCounts,
    /// True if the detector panicked (the camera was disabled from then on).
    pub panicked: bool,
}

impl Detection {
    /// Runs `detector` on the frames of `camera`.
    pub fn new(camera: usize, detector: Box<dyn FrameDetector>, max_frame_age_s: f64) -> Self {
        Self {
            camera,
            detector,
            max_frame_age_s,
        }
    }

    /// Runs until the camera intake is gone (or the estimation stage, or the detector panics).
    pub async fn run(
        self,
        mut input: mpsc::Receiver<Held<Frame>>,
        output: mpsc::Sender<Held<EstimationInput>>,
        ctx: StageContext,
    ) -> DetectionStageReport {
        let Self {
            camera,
            mut detector,
            max_frame_age_s,
        } = self;
        let mut report = DetectionStageReport {
            camera,
            ..Default::default()
        };
        while let Some(Held { value: frame, hold }) = input.recv().await {
            let stamp = frame.stamp();
            if ctx.now().seconds_since(stamp) > max_frame_age_s {
                report.dropped_late += 1;
                continue;
            }
            let joined = tokio::task::spawn_blocking(move || {
                run_below_the_control_path();
                let r = detector.detect(&frame);
                (detector, r)
            })
            .await;
            let Ok((d, result)) = joined else {
                tracing::error!("camera {camera}: the detector panicked; camera disabled");
                report.panicked = true;
                return report;
            };
            detector = d;
            let obs = match result {
                Ok(obs) => obs,
                Err(e) => {
                    report.errors += 1;
                    tracing::warn!("camera {camera}: detection failed: {e}");
                    // The frame still tells the estimator that the camera is at `stamp`.
                    Vec::new()
                }
            };
            report.detections += obs.len() as u64;
            let msg = Held {
                value: EstimationInput::Detections {
                    camera,
                    stamp,
                    observations: obs,
                },
                hold,
            };
            if output.send(msg).await.is_err() {
                break;
            }
        }
        report.detector = detector.counts();
        report
    }
}

/// The nice value of the threads that run detection: below the async workers that carry
/// odometry, estimation, execution and the watchdog (nice 0). Measured 2026-12-24 on this
/// 2-core VM: with five 640x480 cameras at 5 Hz (the Spot HIL test), detection at the same
/// priority left odometry 0.5-2.2 s late at the estimator and the watchdog holding the robot
/// dozens of times per run; the scheduler now serves the control path first, and detection
/// sheds late frames (counted) instead.
pub const DETECTION_NICE: i32 = 10;

/// Lowers the calling thread's priority to [`DETECTION_NICE`], once per thread (a blocking
/// pool thread keeps it for later jobs, which are background work too: planning, files).
/// Best effort: a failure (another OS, a sandbox) is logged once and detection goes on.
fn run_below_the_control_path() {
    thread_local! {
        static LOWERED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }
    LOWERED.with(|done| {
        if done.replace(true) {
            return;
        }
        #[cfg(target_os = "linux")]
        {
            // On Linux a thread id names one thread for setpriority (PRIO_PROCESS).
            let tid = rustix::thread::gettid();
            if let Err(e) = rustix::process::setpriority_process(Some(tid), DETECTION_NICE) {
                tracing::debug!("cannot lower the detection thread's priority: {e}");
            }
        }
    });
}
