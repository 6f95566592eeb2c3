//! The soak: an hour (or any duration) of the robot stack over DDS against the simulated robot
//! (`brule simulate` as a child process, the robot side in this process as in `brule trial
//! --hil`), patrolling between the start and the goal while the robot process's vitals
//! ([`crate::runtime::vitals`]) go into a CSV; then the verdict against the targets and a plot.
//!
//! Targets, judged after a warm-up (the first 5 minutes, or the first third of a shorter
//! soak), by comparing the peak of the last quarter of the rows with the peak of the first
//! quarter after the warm-up (peaks, because a tokio runtime's thread pool and an allocator's
//! arenas breathe with the work; a leak raises the peaks):
//! - resident memory grows by less than [`MAX_RSS_GROWTH`] (5 %);
//! - open descriptors and threads do not grow at all;
//! - no control tick after the warm-up comes more than one period late (a gap over two
//!   periods), and the robot keeps patrolling (at least two legs driven to their end).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::runtime::vitals::FIXED_COLUMNS;

/// Largest accepted growth of the resident set after the warm-up, as a fraction.
pub const MAX_RSS_GROWTH: f64 = 0.05;

/// Warm-up excluded from the judgement, s (shorter soaks: a third of their length).
pub const WARMUP_S: f64 = 300.0;

/// Why a vitals CSV cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The file is not a vitals CSV.
    #[error("{path}: line {line}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// Too few rows to judge.
    #[error("{path}: {rows} rows after the warm-up of {warmup_s:.0} s; a soak needs at least 4")]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Rows after the warm-up.
        rows: usize,
        /// The warm-up, s.
        warmup_s: f64,
    },
    /// The plot could not be drawn.
    #[error("plot {path}: {message}")]
    Plot {
        /// The image.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

/// A vitals CSV as read back: column names and one row of numbers per sample.
#[derive(Clone, Debug, PartialEq)]
pub struct VitalsTable {
    /// Column names (the fixed ones first, then the gauges).
    pub columns: Vec<String>,
    /// The samples.
    pub rows: Vec<Vec<f64>>,
}

impl VitalsTable {
    /// Reads `path` (as written by the vitals sampler).
    pub fn read(path: &Path) -> Result<Self, SoakError> {
        let text = std::fs::read_to_string(path).map_err(|source| SoakError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses the text of a vitals CSV that came from `path` (for the messages).
    pub fn parse(text: &str, path: &Path) -> Result<Self, SoakError> {
        let err = |line: usize, message: String| SoakError::Format {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut lines = text.lines();
        let header = lines.next().ok_or_else(|| err(1, "empty file".into()))?;
        let columns: Vec<String> = header.split(',').map(str::to_string).collect();
        if columns.len() < FIXED_COLUMNS.len()
            || columns.iter().zip(FIXED_COLUMNS).any(|(a, b)| a != b)
        {
            return Err(err(
                1,
                format!("the header must begin {}", FIXED_COLUMNS.join(",")),
            ));
        }
        let mut rows = Vec::new();
        for (i, line) in lines.enumerate() {
            let values: Vec<f64> = line
                .split(',')
                .map(|v| v.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
                .collect::<Option<_>>()
                .ok_or_else(|| err(i + 2, format!("not a row of finite numbers: {line:?}")))?;
            if values.len() != columns.len() {
                return Err(err(
                    i + 2,
                    format!("{} values for {} columns", values.len(), columns.len()),
                ));
            }
            rows.push(values);
        }
        Ok(Self { columns, rows })
    }

    /// The values of column `name` (empty when there is none).
    pub fn column(&self, name: &str) -> Vec<f64> {
        match self.columns.iter().position(|c| c == name) {
            Some(i) => self.rows.iter().map(|r| r[i]).collect(),
            None => Vec::new(),
        }
    }
}

/// One target's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// What was checked.
    pub what: String,
    /// The measured value, in words.
    pub measured: String,
    /// Met?
    pub ok: bool,
}

/// The soak's verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct SoakVerdict {
    /// The warm-up excluded, s.
    pub warmup_s: f64,
    /// Resident set: the first quarter's peak after the warm-up, KiB.
    pub rss_early_kib: f64,
    /// Resident set: the last quarter's peak, KiB.
    pub rss_late_kib: f64,
    /// Least-squares slope of the resident set after the warm-up, KiB per hour.
    pub rss_slope_kib_per_h: f64,
    /// Every target.
    pub checks: Vec<Check>,
}

impl SoakVerdict {
    /// True when every target was met.
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.ok)
    }
}

/// Judges `table` (see the module doc): `period_s` is the control period, `legs` the legs the
/// robot drove to their end, `path` names the file in errors.
pub fn judge(
    table: &VitalsTable,
    period_s: f64,
    legs: u64,
    path: &Path,
) -> Result<SoakVerdict, SoakError> {
    let wall = table.column("wall_s");
    let span = wall.last().copied().unwrap_or(0.0);
    let warmup_s = WARMUP_S.min(span / 3.0);
    let after: Vec<usize> = (0..wall.len()).filter(|&i| wall[i] >= warmup_s).collect();
    if after.len() < 4 {
        return Err(SoakError::TooShort {
            path: path.to_path_buf(),
            rows: after.len(),
            warmup_s,
        });
    }
    let quarter = (after.len() / 4).max(1);
    let early = &after[..quarter];
    let late = &after[after.len() - quarter..];
    let peak = |name: &str, rows: &[usize]| {
        let c = table.column(name);
        rows.iter().map(|&i| c[i]).fold(f64::NEG_INFINITY, f64::max)
    };
    let rss_early_kib = peak("rss_kib", early);
    let rss_late_kib = peak("rss_kib", late);
    let growth = rss_late_kib / rss_early_kib - 1.0;
    let rss = table.column("rss_kib");
    let points: Vec<(f64, f64)> = after.iter().map(|&i| (wall[i], rss[i])).collect();
    let rss_slope_kib_per_h = slope(&points) * 3600.0;
    let mut checks = vec![Check {
        what: format!(
            "resident memory grows by less than {:.0} % after the warm-up",
            100.0 * MAX_RSS_GROWTH
        ),
        measured: format!(
            "{:+.2} % ({:.1} -> {:.1} MiB, last quarter's peak against the first's; slope \
             {:+.2} MiB/h)",
            100.0 * growth,
            rss_early_kib / 1024.0,
            rss_late_kib / 1024.0,
            rss_slope_kib_per_h / 1024.0
        ),
        ok: growth < MAX_RSS_GROWTH,
    }];
    for (name, what) in [("fds", "open file descriptors"), ("threads", "threads")] {
        let (a, b) = (peak(name, early), peak(name, late));
        checks.push(Check {
            what: format!("{what} do not grow"),
            measured: format!("peak {a:.0} early, {b:.0} late"),
            ok: b <= a,
        });
    }
    let late_ticks: f64 = table
        .column("control_late")
        .iter()
        .enumerate()
        .filter(|(i, _)| wall[*i] >= warmup_s)
        .map(|(_, v)| v)
        .sum();
    let worst_gap = table
        .column("control_max_gap_s")
        .iter()
        .enumerate()
        .filter(|(i, _)| wall[*i] >= warmup_s)
        .map(|(_, v)| *v)
        .fold(0.0, f64::max);
    checks.push(Check {
        what: format!(
            "no control period missed by more than one period (gap over {:.0} ms)",
            2000.0 * period_s
        ),
        measured: format!(
            "{late_ticks:.0} late ticks; longest gap {:.1} ms (period {:.0} ms)",
            1000.0 * worst_gap,
            1000.0 * period_s
        ),
        ok: late_ticks == 0.0,
    });
    checks.push(Check {
        what: "the robot kept patrolling (at least 2 legs driven to their end)".into(),
        measured: format!("{legs} legs"),
        ok: legs >= 2,
    });
    Ok(SoakVerdict {
        warmup_s,
        rss_early_kib,
        rss_late_kib,
        rss_slope_kib_per_h,
        checks,
    })
}

/// Least-squares slope of `y` on `x` (0 for fewer than two distinct x).
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    if points.len() < 2 {
        return 0.0;
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx > 0.0 { sxy / sxx } else { 0.0 }
}

/// The verdict as Markdown (a table of the targets, then the summary numbers).
pub fn markdown(verdict: &SoakVerdict, table: &VitalsTable, duration_s: f64) -> String {
    let mut s = String::new();
    let wall = table.column("wall_s");
    let _ = writeln!(
        s,
        "Soak of {:.0} s ({} samples over {:.0} s of wall time; warm-up {:.0} s excluded): {}\n",
        duration_s,
        table.rows.len(),
        wall.last().copied().unwrap_or(0.0),
        verdict.warmup_s,
        if verdict.passed() {
            "every target met"
        } else {
            "TARGETS MISSED"
        }
    );
    let _ = writeln!(s, "| target | measured | met |");
    let _ = writeln!(s, "|---|---|---|");
    for c in &verdict.checks {
        let _ = writeln!(
            s,
            "| {} | {} | {} |",
            c.what,
            c.measured,
            if c.ok { "yes" } else { "**no**" }
        );
    }
    // The gauges' range over the soak: a queue that fills or a counter that climbs shows here.
    let _ = writeln!(s, "\n| column | min | max | last |");
    let _ = writeln!(s, "|---|---|---|---|");
    for name in table.columns.iter().skip(1) {
        let c = table.column(name);
        let min = c.iter().copied().fold(f64::INFINITY, f64::min);
        let max = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let _ = writeln!(
            s,
            "| {name} | {min} | {max} | {} |",
            c.last().copied().unwrap_or(f64::NAN)
        );
    }
    s
}

/// One line of a panel: its legend, its values (one per row) and its colour.
type Line<'a> = (&'a str, Vec<f64>, plotters::style::RGBColor);

/// Plots the soak (PNG): resident memory, descriptors and threads, and the worst control gap
/// per sample against the one-period-late line, over wall time in minutes.
pub fn plot(table: &VitalsTable, period_s: f64, path: &Path) -> Result<(), SoakError> {
    use plotters::prelude::*;
    crate::fonts::register_plot_font();
    let err = |e: &dyn std::fmt::Display| SoakError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let minutes: Vec<f64> = table.column("wall_s").iter().map(|s| s / 60.0).collect();
    let x_end = minutes.last().copied().unwrap_or(1.0).max(1e-3);
    let root = BitMapBackend::new(path, (1000, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let panels = root.split_evenly((3, 1));
    let series: [(&str, Vec<Line<'_>>); 3] = [
        (
            "resident memory (MiB)",
            vec![(
                "RSS",
                table.column("rss_kib").iter().map(|k| k / 1024.0).collect(),
                BLUE,
            )],
        ),
        (
            "descriptors and threads",
            vec![
                ("open fds", table.column("fds"), RED),
                ("threads", table.column("threads"), GREEN),
            ],
        ),
        (
            "worst control gap per sample (ms)",
            vec![
                (
                    "gap",
                    table
                        .column("control_max_gap_s")
                        .iter()
                        .map(|s| 1000.0 * s)
                        .collect(),
                    BLACK,
                ),
                (
                    "one period late",
                    vec![2000.0 * period_s; minutes.len()],
                    RED,
                ),
            ],
        ),
    ];
    for (area, (title, lines)) in panels.iter().zip(series) {
        let y_max = lines
            .iter()
            .flat_map(|l| l.1.iter().copied())
            .fold(0.0, f64::max)
            * 1.1
            + 1e-9;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x_end, 0.0..y_max)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("wall time (min)")
            .draw()
            .map_err(|e| err(&e))?;
        for (name, values, colour) in lines {
            chart
                .draw_series(LineSeries::new(
                    minutes.iter().copied().zip(values),
                    colour.stroke_width(2),
                ))
                .map_err(|e| err(&e))?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(rows: &[(f64, f64, f64, f64, f64)]) -> VitalsTable {
        let mut text = format!("{},queue\n", FIXED_COLUMNS.join(","));
        for (t, rss, fds, threads, late) in rows {
            text.push_str(&format!("{t},{rss},{fds},{threads},20,0.06,{late},0\n"));
        }
        VitalsTable::parse(&text, Path::new("v.csv")).expect("parses")
    }

    fn steady(n: usize, rss: impl Fn(f64) -> f64) -> VitalsTable {
        let rows: Vec<_> = (0..n)
            .map(|i| {
                let t = 10.0 * i as f64;
                (t, rss(t), 40.0, 12.0, 0.0)
            })
            .collect();
        table(&rows)
    }

    #[test]
    fn a_flat_soak_passes_and_a_leak_of_ten_percent_an_hour_fails() {
        let flat = steady(361, |_| 50_000.0);
        let v = judge(&flat, 0.05, 40, Path::new("v.csv")).expect("judged");
        assert!(v.passed(), "{v:?}");
        assert_eq!(v.warmup_s, 300.0);
        assert!(v.rss_slope_kib_per_h.abs() < 1e-6);
        // 10 % an hour: the last quarter's peak is well over 5 % above the first's.
        let leak = steady(361, |t| 50_000.0 * (1.0 + 0.1 * t / 3600.0));
        let v = judge(&leak, 0.05, 40, Path::new("v.csv")).expect("judged");
        assert!(!v.checks[0].ok, "{v:?}");
        assert!((v.rss_slope_kib_per_h - 5_000.0).abs() < 1.0, "{v:?}");
    }

    /// The targets `v` missed.
    fn missed(v: &SoakVerdict) -> Vec<&str> {
        v.checks
            .iter()
            .filter(|c| !c.ok)
            .map(|c| c.what.as_str())
            .collect()
    }

    #[test]
    fn a_growing_descriptor_count_a_late_tick_or_a_stalled_patrol_fails_its_own_check() {
        let mut rows: Vec<_> = (0..100)
            .map(|i| (10.0 * i as f64, 50_000.0, 40.0, 12.0, 0.0))
            .collect();
        rows[99].2 = 41.0;
        let v = judge(&table(&rows), 0.05, 10, Path::new("v.csv")).expect("judged");
        let failed = missed(&v);
        assert_eq!(failed, ["open file descriptors do not grow"]);
        rows[99].2 = 40.0;
        rows[60].4 = 1.0;
        let v = judge(&table(&rows), 0.05, 1, Path::new("v.csv")).expect("judged");
        let failed = missed(&v);
        assert_eq!(failed.len(), 2, "{failed:?}");
        assert!(failed[0].starts_with("no control period missed"));
        assert!(failed[1].starts_with("the robot kept patrolling"));
        // A late tick during the warm-up (start-up, discovery) is not held against it.
        rows[60].4 = 0.0;
        rows[2].4 = 3.0;
        assert!(
            judge(&table(&rows), 0.05, 10, Path::new("v.csv"))
                .expect("judged")
                .passed()
        );
    }

    #[test]
    fn a_bad_csv_names_the_file_and_the_line() {
        let e = VitalsTable::parse("wall_s,rss\n", Path::new("soak/v.csv")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("soak/v.csv: line 1: the header must begin"),
            "{e}"
        );
        let text = format!(
            "{}\n1,2,3,4,5,6,7\n1,2,NaN,4,5,6,7\n",
            FIXED_COLUMNS.join(",")
        );
        let e = VitalsTable::parse(&text, Path::new("v.csv")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("v.csv: line 3: not a row of finite numbers"),
            "{e}"
        );
        let short = steady(3, |_| 1.0);
        let e = judge(&short, 0.05, 2, Path::new("v.csv")).unwrap_err();
        assert!(matches!(e, SoakError::TooShort { .. }), "{e}");
    }

    #[test]
    fn the_plot_is_a_png() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("soak.png");
        plot(&steady(50, |t| 40_000.0 + t), 0.05, &path).expect("plotted");
        let bytes = std::fs::read(&path).expect("written");
        assert_eq!(&bytes[1..4], b"PNG");
    }
}
