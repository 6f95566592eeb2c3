//! What every stage shares, written once: the clock, the shutdown signal, the watchdog's input
//! stamps, the run's events, telemetry (failures counted), and the way into the recorder
//! (bounded; a full queue drops the record and counts it, never blocking the sender).

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use parking_lot::Mutex;
use tokio::sync::{mpsc, watch};

use super::messages::{Held, Record};
use crate::execution::{Fault, InputStamps};
use crate::runtime::{RunEvent, RunEventKind};
use crate::sensors::{Clock, EstimateReport, SensorError, Telemetry};
use crate::types::Stamp;

/// Counters shared by every stage (the rest each stage owns and returns in its report).
#[derive(Debug, Default)]
struct SharedCounts {
    telemetry_errors: AtomicU64,
    records_dropped: AtomicU64,
}

/// The context a stage runs in. Cheap to clone: one per stage.
#[derive(Clone)]
pub struct StageContext {
    clock: Arc<dyn Clock>,
    shutdown: watch::Receiver<bool>,
    stamps: Arc<Mutex<InputStamps>>,
    events: Arc<Mutex<Vec<RunEvent>>>,
    telemetry: Arc<Mutex<Box<dyn Telemetry>>>,
    recorder: mpsc::Sender<Held<Record>>,
    counts: Arc<SharedCounts>,
}

impl StageContext {
    /// A context on `clock` for `n_cameras` cameras; `shutdown` turning true stops the intake
    /// stages, `recorder` is the recorder stage's queue.
    pub fn new(
        clock: Arc<dyn Clock>,
        shutdown: watch::Receiver<bool>,
        recorder: mpsc::Sender<Held<Record>>,
        telemetry: Box<dyn Telemetry>,
        n_cameras: usize,
    ) -> Self {
        Self {
            clock,
            shutdown,
            stamps: Arc::new(Mutex::new(InputStamps {
                cameras: vec![None; n_cameras],
                ..Default::default()
            })),
            events: Arc::default(),
            telemetry: Arc::new(Mutex::new(telemetry)),
            recorder,
            counts: Arc::default(),
        }
    }

    /// The clock.
    pub fn clock(&self) -> &Arc<dyn Clock> {
        &self.clock
    }

    /// The current time.
    pub fn now(&self) -> Stamp {
        self.clock.now()
    }

    /// Runs `f` until it finishes (`Some`) or the pipeline shuts down (`None`).
    pub async fn until_shutdown<F: Future>(&mut self, f: F) -> Option<F::Output> {
        if *self.shutdown.borrow() {
            return None;
        }
        tokio::select! {
            out = f => Some(out),
            _ = self.shutdown.changed() => None,
        }
    }

    /// Updates the watchdog's input stamps.
    pub fn update_stamps(&self, f: impl FnOnce(&mut InputStamps)) {
        f(&mut self.stamps.lock());
    }

    /// The watchdog's input stamps now.
    pub fn stamps(&self) -> InputStamps {
        self.stamps.lock().clone()
    }

    /// Hands `record` to the recorder with a hold (so a simulated run records each instant
    /// before time moves on). Never blocks: when the recorder's queue is full the record is
    /// dropped and counted ([`StageContext::records_dropped`], shown in the run summary).
    pub fn record(&self, record: Record) {
        if let Err(mpsc::error::TrySendError::Full(_)) =
            self.recorder.try_send(Held::new(record, &*self.clock))
        {
            self.counts.records_dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Records an event of the run: logged through `tracing`, kept for the summary (always),
    /// and handed to the recorder.
    pub fn event(
        &self,
        stamp: Stamp,
        kind: RunEventKind,
        message: String,
        estimate: Option<EstimateReport>,
        faults: Vec<Fault>,
    ) {
        match kind {
            RunEventKind::WatchdogTripped | RunEventKind::Aborted | RunEventKind::InputRejected => {
                tracing::warn!("{message}")
            }
            RunEventKind::NoiseModel
                if message.contains(crate::estimation::consistency::MISFIT_WORDS) =>
            {
                tracing::warn!("{message}")
            }
            _ => tracing::info!("{message}"),
        }
        let e = RunEvent {
            stamp,
            kind,
            message,
            estimate,
            faults,
        };
        self.events.lock().push(e.clone());
        self.record(Record::Event(e));
    }

    /// Publishes through the telemetry sink; a failure is counted
    /// ([`StageContext::telemetry_errors`]) and the first one logged, never fatal.
    pub fn publish(&self, f: impl FnOnce(&mut dyn Telemetry) -> Result<(), SensorError>) {
        let result = f(&mut **self.telemetry.lock());
        if let Err(e) = result
            && self.counts.telemetry_errors.fetch_add(1, Ordering::Relaxed) == 0
        {
            tracing::warn!("telemetry: {e} (further failures are counted in the summary)");
        }
    }

    /// What the run's summary needs of this context, without its way into the recorder (so
    /// that the recorder stage ends once every stage has).
    pub fn view(&self) -> ContextView {
        ContextView {
            events: self.events.clone(),
            counts: self.counts.clone(),
        }
    }
}

/// The shared events and counters of a [`StageContext`], read at the end of the run.
pub struct ContextView {
    events: Arc<Mutex<Vec<RunEvent>>>,
    counts: Arc<SharedCounts>,
}

impl ContextView {
    /// Every event, in order.
    pub fn events(&self) -> Vec<RunEvent> {
        self.events.lock().clone()
    }

    /// How many events were kept so far.
    pub fn event_count(&self) -> usize {
        self.events.lock().len()
    }

    /// Telemetry publications that failed.
    pub fn telemetry_errors(&self) -> u64 {
        self.counts.telemetry_errors.load(Ordering::Relaxed)
    }

    /// Records dropped because the recorder's queue was full.
    pub fn records_dropped(&self) -> u64 {
        self.counts.records_dropped.load(Ordering::Relaxed)
    }
}
