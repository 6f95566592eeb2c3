//! The recorder stage: takes every [`Record`] from a bounded queue and hands it to the run's
//! [`RunObserver`] (the MCAP run log, progress lines), off the control path.
//!
//! When the queue is full the sending stage drops the record and counts it
//! (`PipelineCounts::records_dropped`, in the run summary): a slow disk costs log lines,
//! never a late command. Records carry a clock hold, so a simulated run records every
//! instant before time moves on and its log does not depend on the machine's speed.

use tokio::sync::mpsc;

use super::messages::{Held, Record};
use crate::runtime::RunObserver;
use crate::types::Stamp;

/// Records queued for the observer before new ones are dropped. A simulated instant makes a
/// few dozen at most; a wall-clock run has seconds of slack at its rates.
pub const RECORD_QUEUE_DEPTH: usize = 4096;

/// Data time between two records of the landmark estimates, s: a map that changes slowly, at
/// the 1 Hz a ROS user would visualise it, not at the estimate's 50 Hz.
pub const LANDMARKS_PERIOD_S: f64 = 1.0;

/// "Once per period" on data time: due at the first call, then whenever `period_s` has passed
/// since the last time it was due (so a simulated run records at the same stamps everywhere).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Periodic {
    period_s: f64,
    next: Option<Stamp>,
}

impl Periodic {
    /// Due every `period_s` seconds.
    pub fn new(period_s: f64) -> Self {
        Self {
            period_s,
            next: None,
        }
    }

    /// Whether it is due at `now` (and if so, the next time is `now + period`).
    pub fn due(&mut self, now: Stamp) -> bool {
        if self.next.is_some_and(|t| now < t) {
            return false;
        }
        self.next = Some(now.plus_secs(self.period_s));
        true
    }
}

/// The recorder stage.
pub struct Recorder {
    observer: Box<dyn RunObserver>,
}

/// What the recorder did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RecorderReport {
    /// Records handed to the observer.
    pub recorded: u64,
}

impl Recorder {
    /// Records into `observer`.
    pub fn new(observer: Box<dyn RunObserver>) -> Self {
        Self { observer }
    }

    /// Runs until every sender is gone (every other stage has finished); hands the observer
    /// back, so that what the run's caller does after the pipeline still reaches it.
    pub async fn run(
        mut self,
        mut input: mpsc::Receiver<Held<Record>>,
    ) -> (RecorderReport, Box<dyn RunObserver>) {
        let mut report = RecorderReport::default();
        while let Some(Held { value, hold }) = input.recv().await {
            self.observer.record(&value);
            report.recorded += 1;
            drop(hold);
        }
        (report, self.observer)
    }
}
