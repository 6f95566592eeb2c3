//! Input health: once a period, the robot's own report on its inputs (a ROS robot: each
//! topic's messages received, refused and lost) goes out on the telemetry's health channel
//! (`/diagnostics`). A failed publication is counted with the other telemetry failures.

use std::sync::Arc;

use super::context::StageContext;
use crate::sensors::{Clock, InputHealthSource, Ticker};

/// The input health stage.
pub struct InputHealth {
    source: Box<dyn InputHealthSource>,
    ticker: Ticker,
}

impl InputHealth {
    /// Reports `source` every `source.period_s()` on `clock`. Made before any stage is
    /// spawned (a ticker holds a simulated clock until its first tick).
    pub fn new(source: Box<dyn InputHealthSource>, clock: Arc<dyn Clock>) -> Self {
        let ticker = Ticker::new(clock, source.period_s());
        Self { source, ticker }
    }

    /// Runs until shutdown; returns the reports published.
    pub async fn run(mut self, mut ctx: StageContext) -> u64 {
        let mut published = 0;
        // The first tick is at once: the first period starts now.
        if ctx.until_shutdown(self.ticker.tick()).await.is_some() {
            while let Some(now) = ctx.until_shutdown(self.ticker.tick()).await {
                let reports = self.source.reports(now);
                ctx.publish(|t| t.publish_health(&reports));
                published += 1;
            }
        }
        self.ticker.release();
        published
    }
}
