//! The report of a run: box plots of regret and planning time against planner size (BRULE,
//! BRULE-E, optimistic BRM; all families and one panel per family) as SVG, and the
//! reference's table (regret p25/p50/p75, planning time p50/p95 per family, planner, size)
//! in Markdown.
//!
//! In: result rows (a merged `results.csv`). Out: `regret.svg`, `time.svg`,
//! `regret-<family>.svg`, `time-<family>.svg` and `report.md` in a directory. Boxes span
//! p25..p75 with the median as a line; whiskers reach p5 and p95; the diamond is the mean.
//! Hand-written SVG (no fonts needed; the viewer draws the text), deterministic.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::run::{Row, RunError};

/// Planners drawn, with their colours.
const SERIES: [(&str, &str, &str); 3] = [
    ("brule", "BRULE", "#1f77b4"),
    ("brule_e", "BRULE-E", "#ff7f0e"),
    ("optimistic", "Optimistic BRM", "#2ca02c"),
];

/// `text` with the XML special characters escaped (titles and labels come from CSV fields).
pub fn xml_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for ch in text.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// A CSV field as a Markdown table cell: XML-escaped, `|` and `[`/`]` escaped.
fn md_cell(text: &str) -> String {
    xml_escape(text)
        .replace('|', "\\|")
        .replace('[', "\\[")
        .replace(']', "\\]")
}

/// A family name as a file-name part: ASCII letters, digits, `-` and `_` kept, anything
/// else (path separators, dots, spaces) replaced by `_`, so a crafted CSV cannot write
/// outside the report directory.
pub fn file_stem(text: &str) -> String {
    let s: String = text
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() { "_".to_string() } else { s }
}

/// Linear-interpolation quantile (R type 7) of sorted data; `None` if empty.
pub fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let h = (n - 1) as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    let a = *sorted.get(lo)?;
    let b = *sorted.get(hi)?;
    Some(a + (h - lo as f64) * (b - a))
}

/// Five numbers of a box plot plus the mean and count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxStats {
    /// 5th percentile (lower whisker).
    pub p5: f64,
    /// 25th percentile.
    pub p25: f64,
    /// Median.
    pub p50: f64,
    /// 75th percentile.
    pub p75: f64,
    /// 95th percentile (upper whisker).
    pub p95: f64,
    /// Mean.
    pub mean: f64,
    /// Standard error of the mean.
    pub stderr: f64,
    /// Number of values.
    pub n: usize,
}

impl BoxStats {
    /// Statistics of the finite values of `values`; `None` if there are none.
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        Some(Self {
            p5: quantile(&v, 0.05)?,
            p25: quantile(&v, 0.25)?,
            p50: quantile(&v, 0.5)?,
            p75: quantile(&v, 0.75)?,
            p95: quantile(&v, 0.95)?,
            mean,
            stderr: (var / n as f64).sqrt(),
            n,
        })
    }
}

/// Which value of a row to plot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// Regret (plan mass - privileged mass).
    Regret,
    /// Planning wall time, seconds (log axis).
    PlanTime,
}

impl Measure {
    fn of(self, r: &Row) -> f64 {
        match self {
            Measure::Regret => r.regret,
            Measure::PlanTime => r.plan_time_s,
        }
    }
}

type Groups = BTreeMap<(usize, usize), Vec<f64>>;

/// Values grouped by (size, series index) for the rows of `family` (None: all).
fn group(rows: &[Row], family: Option<&str>, m: Measure) -> Groups {
    let mut g: Groups = BTreeMap::new();
    for r in rows {
        if r.status != "ok" || family.is_some_and(|f| f != r.family) {
            continue;
        }
        if let Some(si) = SERIES.iter().position(|(name, _, _)| *name == r.planner) {
            g.entry((r.size, si)).or_default().push(m.of(r));
        }
    }
    g
}

/// A box plot as SVG text.
pub fn box_plot(title: &str, rows: &[Row], family: Option<&str>, m: Measure) -> String {
    let groups = group(rows, family, m);
    let stats: BTreeMap<(usize, usize), BoxStats> = groups
        .iter()
        .filter_map(|(k, v)| {
            let v: Vec<f64> = match m {
                Measure::PlanTime => v.iter().copied().filter(|x| *x > 0.0).collect(),
                Measure::Regret => v.clone(),
            };
            BoxStats::of(&v).map(|s| (*k, s))
        })
        .collect();
    let sizes: Vec<usize> = {
        let mut s: Vec<usize> = stats.keys().map(|k| k.0).collect();
        s.dedup();
        s
    };
    let log = m == Measure::PlanTime;
    let tf = |v: f64| if log { v.max(1e-9).log10() } else { v };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in stats.values() {
        lo = lo.min(tf(s.p5)).min(tf(s.mean));
        hi = hi.max(tf(s.p95)).max(tf(s.mean));
    }
    if !lo.is_finite() || !hi.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    if log {
        lo = lo.floor();
        hi = hi.ceil();
    }
    if hi - lo < 1e-12 {
        lo -= 0.5;
        hi += 0.5;
    }
    let pad = if log { 0.0 } else { 0.05 * (hi - lo) };
    let (lo, hi) = (lo - pad, hi + pad);
    let (w, h) = (760.0, 420.0);
    let (left, right, top, bottom) = (90.0, 20.0, 40.0, 70.0);
    let pw = w - left - right;
    let ph = h - top - bottom;
    let y = |v: f64| top + ph * (1.0 - (tf(v) - lo) / (hi - lo));
    let yt = |t: f64| top + ph * (1.0 - (t - lo) / (hi - lo));
    let slot = pw / sizes.len().max(1) as f64;
    let bw = slot / (SERIES.len() as f64 + 1.0);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{left}" y="24" font-size="15">{}</text>"#,
        xml_escape(title)
    );
    // Axes and y ticks.
    let _ = writeln!(
        s,
        r#"<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"#
    );
    let ticks: Vec<f64> = if log {
        (lo.round() as i64..=hi.round() as i64)
            .map(|e| e as f64)
            .collect()
    } else {
        (0..=5).map(|i| lo + (hi - lo) * i as f64 / 5.0).collect()
    };
    for t in ticks {
        let ty = yt(t);
        let label = if log {
            format!("1e{}", t as i64)
        } else {
            format!("{t:.3e}")
        };
        let _ = writeln!(
            s,
            r##"<line x1="{left}" y1="{ty:.1}" x2="{:.1}" y2="{ty:.1}" stroke="#dddddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{label}</text>"##,
            left + pw,
            left - 6.0,
            ty + 4.0
        );
    }
    let ylabel = match m {
        Measure::Regret => "regret (plan mass - privileged mass)",
        Measure::PlanTime => "planning time (s, log scale)",
    };
    let _ = writeln!(
        s,
        r#"<text x="16" y="{:.1}" transform="rotate(-90 16 {:.1})" text-anchor="middle">{ylabel}</text>"#,
        top + ph / 2.0,
        top + ph / 2.0
    );
    if !log && lo < 0.0 && hi > 0.0 {
        let _ = writeln!(
            s,
            r##"<line x1="{left}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#888888" stroke-dasharray="4 3"/>"##,
            yt(0.0),
            left + pw,
            yt(0.0)
        );
    }
    for (xi, size) in sizes.iter().enumerate() {
        let x0 = left + slot * xi as f64;
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{size}</text>"#,
            x0 + slot / 2.0,
            top + ph + 18.0
        );
        for (si, (_, _, colour)) in SERIES.iter().enumerate() {
            let Some(b) = stats.get(&(*size, si)) else {
                continue;
            };
            let cx = x0 + bw * (si as f64 + 1.0);
            let half = bw * 0.4;
            let _ = writeln!(
                s,
                r#"<line x1="{cx:.1}" y1="{:.1}" x2="{cx:.1}" y2="{:.1}" stroke="{colour}"/>"#,
                y(b.p5),
                y(b.p95)
            );
            let _ = writeln!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{colour}" fill-opacity="0.35" stroke="{colour}"><title>n={} p25={:.3e} p50={:.3e} p75={:.3e}</title></rect>"#,
                cx - half,
                y(b.p75),
                2.0 * half,
                (y(b.p25) - y(b.p75)).max(0.5),
                b.n,
                b.p25,
                b.p50,
                b.p75
            );
            let _ = writeln!(
                s,
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{colour}" stroke-width="2"/>"#,
                cx - half,
                y(b.p50),
                cx + half,
                y(b.p50)
            );
            let my = y(b.mean);
            let _ = writeln!(
                s,
                r#"<path d="M {cx:.1} {:.1} l 4 4 l -4 4 l -4 -4 z" fill="{colour}"/>"#,
                my - 4.0
            );
        }
    }
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">planner size (BRULE components K, BRULE-E samples N)</text>"#,
        left + pw / 2.0,
        top + ph + 38.0
    );
    for (si, (_, label, colour)) in SERIES.iter().enumerate() {
        let lx = left + 10.0 + 170.0 * si as f64;
        let ly = h - 14.0;
        let _ = writeln!(
            s,
            r#"<rect x="{lx:.1}" y="{:.1}" width="12" height="12" fill="{colour}" fill-opacity="0.6"/><text x="{:.1}" y="{ly:.1}">{label}</text>"#,
            ly - 10.0,
            lx + 16.0
        );
    }
    let _ = writeln!(s, "</svg>");
    s
}

/// The Markdown table: per family (and all), planner and size.
pub fn table(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| family | planner | size | trials | failed | timed out | regret p25 | regret p50 | regret p75 | regret mean ± s.e. | evaluated size mean | planner's own - evaluated | time p50 (s) | time p95 (s) |"
    );
    let _ = writeln!(
        s,
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    let mut families: Vec<String> = rows.iter().map(|r| r.family.clone()).collect();
    families.sort();
    families.dedup();
    families.push("all".to_string());
    let order = |p: &str| match p {
        "optimistic" => 0,
        "brule" => 1,
        "brule_e" => 2,
        _ => 3,
    };
    for fam in &families {
        let mut keys: Vec<(usize, String, usize)> = rows
            .iter()
            .filter(|r| fam == "all" || &r.family == fam)
            .map(|r| (order(&r.planner), r.planner.clone(), r.size))
            .collect();
        keys.sort();
        keys.dedup();
        for (_, planner, size) in keys {
            let sel: Vec<&Row> = rows
                .iter()
                .filter(|r| {
                    (fam == "all" || &r.family == fam) && r.planner == planner && r.size == size
                })
                .collect();
            let ok: Vec<&Row> = sel.iter().copied().filter(|r| r.status == "ok").collect();
            let regret: Vec<f64> = ok.iter().map(|r| r.regret).collect();
            // The unbiased evaluation of each plan: exact where enumerated, else the mean
            // over the evaluation configurations; and how far the planner's own figure is
            // from it (bounded BRULE's is biased low).
            let evaluated = |r: &Row| {
                if r.exact_size.is_finite() {
                    r.exact_size
                } else {
                    r.expected_size
                }
            };
            let eval_sizes: Vec<f64> = ok
                .iter()
                .map(|r| evaluated(r))
                .filter(|v| v.is_finite())
                .collect();
            let own_bias: Vec<f64> = ok
                .iter()
                .map(|r| r.planner_size - evaluated(r))
                .filter(|v| v.is_finite())
                .collect();
            let mean = |v: &[f64]| {
                if v.is_empty() {
                    "-".to_string()
                } else {
                    format!("{:.3e}", v.iter().sum::<f64>() / v.len() as f64)
                }
            };
            let time: Vec<f64> = sel.iter().map(|r| r.plan_time_s).collect();
            let (rb, tb) = (BoxStats::of(&regret), BoxStats::of(&time));
            let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3e}"));
            let _ = writeln!(
                s,
                "| {} | {} | {size} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                md_cell(fam),
                md_cell(&planner),
                sel.len(),
                sel.len() - ok.len(),
                sel.iter().filter(|r| r.timed_out).count(),
                fmt(rb.map(|b| b.p25)),
                fmt(rb.map(|b| b.p50)),
                fmt(rb.map(|b| b.p75)),
                rb.map_or("-".to_string(), |b| format!(
                    "{:.3e} ± {:.1e}",
                    b.mean, b.stderr
                )),
                mean(&eval_sizes),
                mean(&own_bias),
                tb.map_or("-".to_string(), |b| format!("{:.4}", b.p50)),
                tb.map_or("-".to_string(), |b| format!("{:.4}", b.p95)),
            );
        }
    }
    s
}

/// Writes the figures and `report.md` into `out`; returns the files written.
pub fn write_report(rows: &[Row], out: &Path) -> Result<Vec<PathBuf>, RunError> {
    std::fs::create_dir_all(out).map_err(|source| RunError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let mut files = Vec::new();
    let mut put = |name: String, text: String| -> Result<(), RunError> {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(|source| RunError::Io {
            path: path.clone(),
            source,
        })?;
        files.push(path);
        Ok(())
    };
    put(
        "regret.svg".into(),
        box_plot(
            "Regret against planner size, all environments",
            rows,
            None,
            Measure::Regret,
        ),
    )?;
    put(
        "time.svg".into(),
        box_plot(
            "Planning time against planner size, all environments",
            rows,
            None,
            Measure::PlanTime,
        ),
    )?;
    let mut families: Vec<String> = rows.iter().map(|r| r.family.clone()).collect();
    families.sort();
    families.dedup();
    for f in &families {
        let stem = file_stem(f);
        put(
            format!("regret-{stem}.svg"),
            box_plot(
                &format!("Regret, {f} family"),
                rows,
                Some(f),
                Measure::Regret,
            ),
        )?;
        put(
            format!("time-{stem}.svg"),
            box_plot(
                &format!("Planning time, {f} family"),
                rows,
                Some(f),
                Measure::PlanTime,
            ),
        )?;
    }
    let mut md = String::new();
    let _ = writeln!(md, "# Experiment report\n");
    let _ = writeln!(
        md,
        "{} rows. \"timed out\": the search hit --plan-timeout-s and returned its best goal arrival so far. Regret = mean over the evaluation configurations of (plan mass - privileged mass); 0 is oracle-level, lower is worse. Boxes: p25..p75, line: median, whiskers: p5..p95, diamond: mean.\n",
        rows.len()
    );
    let _ = writeln!(md, "![regret](regret.svg)\n\n![time](time.svg)\n");
    for f in &families {
        let stem = file_stem(f);
        let _ = writeln!(
            md,
            "![regret {0}](regret-{stem}.svg) ![time {0}](time-{stem}.svg)\n",
            md_cell(f)
        );
    }
    md.push_str(&table(rows));
    put("report.md".into(), md)?;
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_the_linear_interpolation_definition() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.5), Some(3.0));
        assert_eq!(quantile(&v, 0.25), Some(2.0));
        assert_eq!(quantile(&v, 0.1), Some(1.4));
        assert_eq!(quantile(&v, 1.0), Some(5.0));
        assert_eq!(quantile(&[], 0.5), None);
        let b = BoxStats::of(&[4.0, f64::NAN, 2.0, 6.0]).unwrap();
        assert_eq!((b.n, b.p50, b.mean), (3, 4.0, 4.0));
        assert!((b.stderr - (4.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn crafted_family_names_stay_inside_the_report_directory() {
        assert_eq!(file_stem("../../etc/x y"), "______etc_x_y");
        assert_eq!(file_stem("spatial-2_b"), "spatial-2_b");
        assert_eq!(file_stem(""), "_");
        assert_eq!(xml_escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
        let dir = tempfile::tempdir().unwrap();
        let row = Row {
            env: "e".into(),
            family: "../evil<f>".into(),
            trial: 0,
            planner: "brule".into(),
            size: 1,
            status: "ok".into(),
            timed_out: false,
            plan_time_s: 0.1,
            expected_size: 0.5,
            expected_size_se: 0.01,
            exact_size: 0.49,
            planner_size: 0.4,
            regret: -0.1,
            eval_samples: 1,
            plan: "S G".into(),
            start_x_m: 0.0,
            start_y_m: 0.0,
            goal_x_m: 1.0,
            goal_y_m: 1.0,
        };
        let files = write_report(&[row], &dir.path().join("r")).unwrap();
        for f in &files {
            assert!(f.starts_with(dir.path().join("r")), "{}", f.display());
            let text = std::fs::read_to_string(f).unwrap();
            assert!(!text.contains("<f>"), "{}", f.display());
        }
        assert!(files.iter().any(|f| f.ends_with("regret-___evil_f_.svg")));
    }
}
