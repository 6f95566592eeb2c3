//! Camera intake (one per camera): reads frames, marks the camera fresh for the watchdog, and
//! queues each frame for its detection stage. A frame that finds the queue full is dropped
//! and counted: detection must never fall behind the camera by more than the queue.

use tokio::sync::mpsc;

use super::context::StageContext;
use super::messages::Held;
use super::messages::Record;
use crate::sensors::{Camera, Frame, SensorError};

/// The camera intake stage of one camera.
pub struct CameraIntake {
    camera: Box<dyn Camera>,
    record_frames: bool,
}

/// What one camera intake saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CameraIntakeReport {
    /// The camera's index.
    pub camera: usize,
    /// Frames received.
    pub received: u64,
    /// Frames dropped because the detection queue was full.
    pub dropped_queue_full: u64,
    /// Errors the source reported (other than closing).
    pub source_errors: u64,
}

impl CameraIntake {
    /// Reads `camera`; `record_frames` hands a copy of every frame to the recorder (the run
    /// log keeps raw images only when asked: they are large).
    pub fn new(camera: Box<dyn Camera>, record_frames: bool) -> Self {
        Self {
            camera,
            record_frames,
        }
    }

    /// Runs until shutdown, the camera closes, or its detection stage is gone.
    pub async fn run(
        mut self,
        output: mpsc::Sender<Held<Frame>>,
        mut ctx: StageContext,
    ) -> CameraIntakeReport {
        let mut report = CameraIntakeReport {
            camera: self.camera.index(),
            ..Default::default()
        };
        while let Some(r) = ctx.until_shutdown(self.camera.next_frame()).await {
            let frame = match r {
                Ok(Some(f)) => f,
                Ok(None) => continue,
                Err(SensorError::Closed { .. }) => break,
                Err(e) => {
                    report.source_errors += 1;
                    tracing::warn!("camera {}: {e}", self.camera.name());
                    continue;
                }
            };
            report.received += 1;
            let (i, stamp) = (frame.camera(), frame.stamp());
            ctx.update_stamps(|s| {
                if let Some(st) = s.cameras.get_mut(i) {
                    *st = Some(st.map_or(stamp, |old| old.max(stamp)));
                }
            });
            if self.record_frames {
                ctx.record(Record::Frame(frame.clone()));
            }
            match output.try_send(Held::new(frame, &**ctx.clock())) {
                Ok(()) => {}
                Err(mpsc::error::TrySendError::Full(_)) => report.dropped_queue_full += 1,
                Err(mpsc::error::TrySendError::Closed(_)) => break,
            }
        }
        report
    }
}
