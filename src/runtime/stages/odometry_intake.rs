//! Odometry intake: reads the robot's odometry source and passes every reading on to the
//! estimation stage. Nothing is dropped here: the send waits for the estimation stage
//! (odometry is small and the estimator fast), and validation is the estimator's.

use tokio::sync::mpsc;

use super::context::StageContext;
use super::estimation::EstimationInput;
use super::messages::Held;
use crate::sensors::{Odometry, SensorError};

/// The odometry intake stage.
pub struct OdometryIntake {
    source: Box<dyn Odometry>,
}

/// What the odometry intake saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OdometryIntakeReport {
    /// Readings received.
    pub received: u64,
    /// Errors the source reported (other than closing).
    pub source_errors: u64,
}

impl OdometryIntake {
    /// Reads `source`.
    pub fn new(source: Box<dyn Odometry>) -> Self {
        Self { source }
    }

    /// Runs until shutdown, the source closes, or the estimation stage is gone.
    pub async fn run(
        mut self,
        output: mpsc::Sender<Held<EstimationInput>>,
        mut ctx: StageContext,
    ) -> OdometryIntakeReport {
        let mut report = OdometryIntakeReport::default();
        while let Some(r) = ctx.until_shutdown(self.source.next_reading()).await {
            let reading = match r {
                Ok(Some(r)) => r,
                Ok(None) => continue,
                Err(SensorError::Closed { .. }) => break,
                Err(e) => {
                    report.source_errors += 1;
                    tracing::warn!("odometry: {e}");
                    continue;
                }
            };
            report.received += 1;
            let msg = Held::new(EstimationInput::Odometry(reading), &**ctx.clock());
            if output.send(msg).await.is_err() {
                break;
            }
        }
        report
    }
}
