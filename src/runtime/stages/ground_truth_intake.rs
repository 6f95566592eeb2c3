//! Ground-truth intake: a simulator's true pose (hardware-in-the-loop runs), straight into the
//! run log. Nothing else reads it: the estimate never sees the truth.

use super::context::StageContext;
use super::messages::Record;
use crate::sensors::GroundTruthSource;

/// The ground-truth intake stage.
pub struct GroundTruthIntake {
    source: Box<dyn GroundTruthSource>,
}

impl GroundTruthIntake {
    /// Reads `source`.
    pub fn new(source: Box<dyn GroundTruthSource>) -> Self {
        Self { source }
    }

    /// Runs until shutdown or the source ends; returns the true poses recorded.
    pub async fn run(mut self, mut ctx: StageContext) -> u64 {
        let mut recorded = 0;
        while let Some(Some((stamp, pose))) = ctx.until_shutdown(self.source.next_truth()).await {
            ctx.record(Record::GroundTruth(stamp, pose));
            recorded += 1;
        }
        recorded
    }
}
