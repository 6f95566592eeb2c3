//! The process's vitals over a long run (what a soak watches for slow failure): this
//! process's resident memory, open file descriptors and threads (Linux `/proc/self`), the
//! control loop's period jitter, and the depth of every bounded queue of the pipeline plus the
//! robot transport's own counters (DDS samples lost), sampled every `interval_s` of wall time
//! into a CSV file, one row per sample.
//!
//! The sampler runs on the wall clock whatever clock the robot runs on: a leak or a stall is a
//! property of the process, not of the simulated world. It only reads (atomics, channel
//! capacities, `/proc`), so it cannot slow the control path; a row that cannot be written ends
//! the sampling with a warning, never the run.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use parking_lot::Mutex;
use tokio::sync::watch;

/// A named reading taken at every sample (a queue's depth, a transport counter).
pub struct Gauge {
    /// CSV column name (`[a-z0-9_]`).
    pub name: String,
    read: Box<dyn Fn() -> u64 + Send + Sync>,
}

impl Gauge {
    /// A gauge called `name` read by `read`.
    pub fn new(name: impl Into<String>, read: impl Fn() -> u64 + Send + Sync + 'static) -> Self {
        Self {
            name: name.into(),
            read: Box::new(read),
        }
    }

    /// The depth of a bounded tokio queue, read through a weak sender (the sampler never keeps
    /// a queue open); 0 once the queue is gone.
    pub fn queue<T: Send + 'static>(
        name: impl Into<String>,
        queue: tokio::sync::mpsc::WeakSender<T>,
    ) -> Self {
        Self::new(name, move || {
            queue
                .upgrade()
                .map_or(0, |s| (s.max_capacity() - s.capacity()) as u64)
        })
    }

    /// The current reading.
    pub fn read(&self) -> u64 {
        (self.read)()
    }
}

impl std::fmt::Debug for Gauge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Gauge").field("name", &self.name).finish()
    }
}

/// The control loop's timing: the wall time between consecutive control ticks, kept per
/// sampling window (the worst gap, and the ticks that came more than one period late, i.e.
/// a gap over two periods) and in total.
#[derive(Debug)]
pub struct ControlTiming {
    period_s: f64,
    window: Mutex<TimingState>,
}

#[derive(Clone, Copy, Debug, Default)]
struct TimingState {
    last: Option<Instant>,
    ticks: u64,
    max_gap_s: f64,
    late: u64,
    total_ticks: u64,
    total_late: u64,
    worst_gap_s: f64,
}

/// One window of [`ControlTiming`], as a sample row shows it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TimingWindow {
    /// Control ticks in the window.
    pub ticks: u64,
    /// Longest wall time between two ticks in the window, s (0 with fewer than two ticks).
    pub max_gap_s: f64,
    /// Ticks more than one period late (gap over two periods) in the window.
    pub late: u64,
}

/// Totals of a [`ControlTiming`] since the start.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TimingTotals {
    /// Control ticks.
    pub ticks: u64,
    /// Ticks more than one period late.
    pub late: u64,
    /// Longest gap between two ticks, s.
    pub worst_gap_s: f64,
}

impl ControlTiming {
    /// Timing of a loop meant to tick every `period_s` seconds.
    pub fn new(period_s: f64) -> Self {
        Self {
            period_s,
            window: Mutex::new(TimingState::default()),
        }
    }

    /// The nominal period, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// A tick happened now.
    pub fn tick(&self) {
        self.tick_at(Instant::now());
    }

    /// A tick happened at `at` (non-decreasing from call to call).
    pub fn tick_at(&self, at: Instant) {
        let mut w = self.window.lock();
        if let Some(last) = w.last {
            let gap = at.saturating_duration_since(last).as_secs_f64();
            w.max_gap_s = w.max_gap_s.max(gap);
            w.worst_gap_s = w.worst_gap_s.max(gap);
            if gap > 2.0 * self.period_s {
                w.late += 1;
                w.total_late += 1;
            }
        }
        w.last = Some(at);
        w.ticks += 1;
        w.total_ticks += 1;
    }

    /// The window since the last call, and a new window begun.
    pub fn take_window(&self) -> TimingWindow {
        let mut w = self.window.lock();
        let out = TimingWindow {
            ticks: w.ticks,
            max_gap_s: w.max_gap_s,
            late: w.late,
        };
        w.ticks = 0;
        w.max_gap_s = 0.0;
        w.late = 0;
        out
    }

    /// Totals since the start.
    pub fn totals(&self) -> TimingTotals {
        let w = self.window.lock();
        TimingTotals {
            ticks: w.total_ticks,
            late: w.total_late,
            worst_gap_s: w.worst_gap_s,
        }
    }
}

/// What `/proc/self` says of this process.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ProcessVitals {
    /// Resident set size, KiB (`VmRSS`).
    pub rss_kib: u64,
    /// Open file descriptors.
    pub fds: u64,
    /// Threads.
    pub threads: u64,
}

/// Why the vitals could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum VitalsError {
    /// `/proc/self` could not be read (not Linux, or no procfs).
    #[error("cannot read {path}: {source}")]
    Proc {
        /// The file or directory.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// `/proc/self/status` has no `VmRSS` line.
    #[error("/proc/self/status has no VmRSS line")]
    NoRss,
    /// The CSV file could not be written.
    #[error("cannot write the vitals to {path}: {source}")]
    Write {
        /// The CSV file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

/// This process's vitals now.
pub fn read_process_vitals() -> Result<ProcessVitals, VitalsError> {
    let proc_err = |path: &str| {
        let path = PathBuf::from(path);
        move |source| VitalsError::Proc { path, source }
    };
    let status =
        std::fs::read_to_string("/proc/self/status").map_err(proc_err("/proc/self/status"))?;
    let rss_kib = status_kib(&status, "VmRSS:").ok_or(VitalsError::NoRss)?;
    let count = |dir: &str| -> Result<u64, VitalsError> {
        Ok(std::fs::read_dir(dir).map_err(proc_err(dir))?.count() as u64)
    };
    // The descriptor read_dir holds open while it counts is one of them: not counted.
    let fds = count("/proc/self/fd")?.saturating_sub(1);
    let threads = count("/proc/self/task")?;
    Ok(ProcessVitals {
        rss_kib,
        fds,
        threads,
    })
}

/// The value in kB of the `key` line of a `/proc/*/status` text (`VmRSS:   1234 kB`).
fn status_kib(status: &str, key: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix(key))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|n| n.parse().ok())
}

/// The CSV's fixed columns, before the gauges'.
pub const FIXED_COLUMNS: [&str; 7] = [
    "wall_s",
    "rss_kib",
    "fds",
    "threads",
    "control_ticks",
    "control_max_gap_s",
    "control_late",
];

/// Samples the vitals into a CSV file.
pub struct VitalsSampler {
    path: PathBuf,
    interval: Duration,
    timing: Arc<ControlTiming>,
    gauges: Vec<Gauge>,
}

impl VitalsSampler {
    /// A sampler writing to `path` every `interval_s` (wall time) the process's vitals,
    /// `timing`'s window and every gauge.
    pub fn new(
        path: &Path,
        interval_s: f64,
        timing: Arc<ControlTiming>,
        gauges: Vec<Gauge>,
    ) -> Self {
        Self {
            path: path.to_path_buf(),
            interval: Duration::from_secs_f64(interval_s.clamp(1e-3, 86_400.0)),
            timing,
            gauges,
        }
    }

    /// Samples until `shutdown` turns true (one last row then), or until a row cannot be
    /// written. Returns the rows written.
    pub async fn run(self, mut shutdown: watch::Receiver<bool>) -> Result<u64, VitalsError> {
        let write_err = |source| VitalsError::Write {
            path: self.path.clone(),
            source,
        };
        let file = std::fs::File::create(&self.path).map_err(write_err)?;
        let mut out = std::io::LineWriter::new(file);
        let mut header: Vec<&str> = FIXED_COLUMNS.to_vec();
        header.extend(self.gauges.iter().map(|g| g.name.as_str()));
        writeln!(out, "{}", header.join(",")).map_err(write_err)?;
        let start = tokio::time::Instant::now();
        let mut ticks = tokio::time::interval_at(start + self.interval, self.interval);
        // A stalled process shows as a late row, not as a burst of rows catching up.
        ticks.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut rows = 0;
        // The first row at the start: the baseline.
        let mut last = false;
        loop {
            let row = self.row(start.elapsed().as_secs_f64())?;
            writeln!(out, "{row}").map_err(write_err)?;
            rows += 1;
            if last {
                break;
            }
            tokio::select! {
                _ = ticks.tick() => {}
                changed = shutdown.changed() => {
                    last = changed.is_err() || *shutdown.borrow();
                }
            }
        }
        out.flush().map_err(write_err)?;
        Ok(rows)
    }

    fn row(&self, wall_s: f64) -> Result<String, VitalsError> {
        let p = read_process_vitals()?;
        let t = self.timing.take_window();
        let mut row = format!(
            "{wall_s:.3},{},{},{},{},{:.6},{}",
            p.rss_kib, p.fds, p.threads, t.ticks, t.max_gap_s, t.late
        );
        for g in &self.gauges {
            row.push_str(&format!(",{}", g.read()));
        }
        Ok(row)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gap_over_two_periods_is_late_and_the_window_restarts() {
        let t = ControlTiming::new(0.05);
        let t0 = Instant::now();
        let at = |s: f64| t0 + Duration::from_secs_f64(s);
        for s in [0.0, 0.05, 0.10, 0.16, 0.30, 0.35] {
            t.tick_at(at(s));
        }
        let w = t.take_window();
        assert_eq!(w.ticks, 6);
        assert!((w.max_gap_s - 0.14).abs() < 1e-9, "{w:?}");
        // 0.06 is late by less than a period; 0.14 by more.
        assert_eq!(w.late, 1);
        assert_eq!(t.take_window(), TimingWindow::default());
        t.tick_at(at(0.40));
        let w = t.take_window();
        assert_eq!((w.ticks, w.late), (1, 0));
        assert!((w.max_gap_s - 0.05).abs() < 1e-9, "{w:?}");
        let total = t.totals();
        assert_eq!((total.ticks, total.late), (7, 1));
        assert!((total.worst_gap_s - 0.14).abs() < 1e-9);
    }

    #[test]
    fn the_status_line_is_read_in_kib() {
        let status = "Name:\tbrule\nVmPeak:\t  9000 kB\nVmRSS:\t   12345 kB\nThreads:\t7\n";
        assert_eq!(status_kib(status, "VmRSS:"), Some(12345));
        assert_eq!(status_kib(status, "VmSwap:"), None);
    }

    #[test]
    fn this_process_has_memory_descriptors_and_threads() {
        let before = read_process_vitals().expect("procfs");
        assert!(before.rss_kib > 100, "{before:?}");
        assert!(before.threads >= 1);
        let files: Vec<std::fs::File> = (0..5)
            .map(|_| std::fs::File::open("/proc/self/status").expect("open"))
            .collect();
        let during = read_process_vitals().expect("procfs");
        drop(files);
        // Other tests of this binary open and close files too: at least the five held here.
        assert!(during.fds >= 5, "{during:?}");
    }

    #[tokio::test]
    async fn the_sampler_writes_a_header_a_baseline_and_a_last_row() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("vitals.csv");
        let timing = Arc::new(ControlTiming::new(0.05));
        let (tx, rx) = tokio::sync::mpsc::channel::<u8>(4);
        tx.try_send(1).expect("room");
        tx.try_send(2).expect("room");
        let gauges = vec![
            Gauge::queue("queue", tx.downgrade()),
            Gauge::new("seven", || 7),
        ];
        let sampler = VitalsSampler::new(&path, 0.02, timing.clone(), gauges);
        let (stop_tx, stop_rx) = watch::channel(false);
        let task = tokio::spawn(sampler.run(stop_rx));
        for _ in 0..5 {
            timing.tick();
            tokio::time::sleep(Duration::from_millis(15)).await;
        }
        stop_tx.send(true).expect("sampler alive");
        let rows = task.await.expect("joined").expect("written");
        drop(rx);
        let text = std::fs::read_to_string(&path).expect("csv");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "wall_s,rss_kib,fds,threads,control_ticks,control_max_gap_s,control_late,queue,seven"
        );
        assert_eq!(lines.len() as u64, rows + 1);
        assert!(rows >= 2, "{text}");
        let ticks: u64 = lines[1..]
            .iter()
            .map(|l| {
                l.split(',')
                    .nth(4)
                    .expect("column")
                    .parse::<u64>()
                    .expect("count")
            })
            .sum();
        assert_eq!(ticks, 5, "{text}");
        for l in &lines[1..] {
            let cols: Vec<&str> = l.split(',').collect();
            assert_eq!(cols.len(), 9, "{l}");
            assert_eq!(cols[7], "2", "two queued: {l}");
            assert_eq!(cols[8], "7");
        }
    }
}
