//! The report of a run: box plots of regret and planning time against planner size (BRULE,
//! BRULE-E, optimistic BRM; all families and one panel per family) as SVG, and the
//! reference's table (regret p25/p50/p75, planning time p50/p95 per family, planner, size)
//! in Markdown.
//!
//! In: result rows (a merged `results.csv`). Out: `regret.svg`, `time.svg`,
//! `regret-<family>.svg`, `time-<family>.svg` and `report.md` in a directory. Boxes span
//! p25..p75 with the median as a line; whiskers reach p5 and p95; the diamond is the mean.
//! Drawn with plotters' SVG backend like the analysis figures; deterministic.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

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

/// Width and height of a box plot, pixels.
const BOX_PLOT_PX: (u32, u32) = (760, 420);

/// A box plot as SVG text, drawn with plotters (text in the embedded DejaVu Sans registered
/// by [`crate::fonts::register_plot_font`]). A drawing failure (none is expected for an
/// in-memory SVG) is logged and leaves the figure incomplete rather than failing the report.
pub fn box_plot(title: &str, rows: &[Row], family: Option<&str>, m: Measure) -> String {
    crate::fonts::register_plot_font();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, BOX_PLOT_PX).into_drawing_area();
        if let Err(e) = draw_box_plot(&root, title, rows, family, m) {
            tracing::error!("box plot {title:?}: {e}");
        }
    }
    out
}

/// Box statistics of the rows of `family` per (size, series index); planning times that are
/// not positive are dropped (log axis).
fn box_stats(rows: &[Row], family: Option<&str>, m: Measure) -> BTreeMap<(usize, usize), BoxStats> {
    group(rows, family, m)
        .iter()
        .filter_map(|(k, v)| {
            let v: Vec<f64> = match m {
                Measure::PlanTime => v.iter().copied().filter(|x| *x > 0.0).collect(),
                Measure::Regret => v.clone(),
            };
            BoxStats::of(&v).map(|s| (*k, s))
        })
        .collect()
}

/// `#rrggbb` as a plotters colour (the series table holds literals, so a bad one is black).
fn rgb(hex: &str) -> RGBColor {
    let c = |i: usize| {
        hex.get(i..i + 2)
            .and_then(|h| u8::from_str_radix(h, 16).ok())
            .unwrap_or(0)
    };
    RGBColor(c(1), c(3), c(5))
}

/// A value in axis units: log10 of seconds for time (`log`), regret as is.
fn axis_value(v: f64, log: bool) -> f64 {
    if log { v.max(1e-9).log10() } else { v }
}

/// The y range (axis units) that holds every box's p5..p95 and mean: whole decades on a log
/// axis, 5 % padding on a linear one, never empty.
fn axis_range(stats: &BTreeMap<(usize, usize), BoxStats>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in stats.values() {
        lo = lo.min(axis_value(s.p5, log)).min(axis_value(s.mean, log));
        hi = hi.max(axis_value(s.p95, log)).max(axis_value(s.mean, log));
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
    (lo - pad, hi + pad)
}

fn draw_box_plot<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    rows: &[Row],
    family: Option<&str>,
    m: Measure,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let stats = box_stats(rows, family, m);
    let sizes: Vec<usize> = {
        let mut s: Vec<usize> = stats.keys().map(|k| k.0).collect();
        s.dedup();
        s
    };
    let log = m == Measure::PlanTime;
    let tf = |v: f64| axis_value(v, log);
    let (lo, hi) = axis_range(&stats, log);
    let slots = sizes.len().max(1);
    let ylabel = match m {
        Measure::Regret => "regret (plan mass - privileged mass)",
        Measure::PlanTime => "planning time (s, log scale)",
    };
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 19))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..slots as f64, lo..hi)?;
    let size_label = |x: &f64| {
        // Slot i spans [i, i + 1); its label sits at the centre.
        let i = (x - 0.5).round();
        if (x - 0.5 - i).abs() < 1e-6 && i >= 0.0 {
            sizes
                .get(i as usize)
                .map(|s| s.to_string())
                .unwrap_or_default()
        } else {
            String::new()
        }
    };
    let y_label = |t: &f64| {
        if log {
            format!("1e{}", t.round() as i64)
        } else {
            format!("{t:.3e}")
        }
    };
    let y_ticks = if log {
        (hi - lo).round() as usize + 1
    } else {
        6
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(2 * slots + 1)
        .x_label_formatter(&size_label)
        .y_labels(y_ticks)
        .y_label_formatter(&y_label)
        .x_desc("planner size (BRULE components K, BRULE-E samples N)")
        .y_desc(ylabel)
        .draw()?;
    if !log && lo < 0.0 && hi > 0.0 {
        chart.draw_series(DashedLineSeries::new(
            [(0.0, 0.0), (slots as f64, 0.0)],
            4,
            3,
            RGBColor(0x88, 0x88, 0x88).stroke_width(1),
        ))?;
    }
    let bw = 1.0 / (SERIES.len() as f64 + 1.0);
    let half = bw * 0.4;
    for (si, (_, label, hex)) in SERIES.iter().enumerate() {
        let c = rgb(hex);
        let mut boxes = Vec::new();
        let mut lines = Vec::new();
        let mut means = Vec::new();
        for (xi, size) in sizes.iter().enumerate() {
            let Some(b) = stats.get(&(*size, si)) else {
                continue;
            };
            let cx = xi as f64 + bw * (si as f64 + 1.0);
            boxes.push(Rectangle::new(
                [(cx - half, tf(b.p25)), (cx + half, tf(b.p75))],
                c.mix(0.35).filled(),
            ));
            boxes.push(Rectangle::new(
                [(cx - half, tf(b.p25)), (cx + half, tf(b.p75))],
                c.stroke_width(1),
            ));
            // Whiskers p5..p25 and p75..p95, the median bold.
            lines.push(PathElement::new(
                vec![(cx, tf(b.p5)), (cx, tf(b.p25))],
                c.stroke_width(1),
            ));
            lines.push(PathElement::new(
                vec![(cx, tf(b.p75)), (cx, tf(b.p95))],
                c.stroke_width(1),
            ));
            lines.push(PathElement::new(
                vec![(cx - half, tf(b.p50)), (cx + half, tf(b.p50))],
                c.stroke_width(3),
            ));
            means.push((cx, tf(b.mean)));
        }
        chart
            .draw_series(boxes)?
            .label(*label)
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 6), (x + 12, y + 6)], c.mix(0.6).filled())
            });
        chart.draw_series(lines)?;
        chart.draw_series(means.into_iter().map(|p| {
            EmptyElement::at(p) + Polygon::new(vec![(0, -4), (4, 0), (0, 4), (-4, 0)], c.filled())
        }))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()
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

    fn row(family: &str, planner: &str, size: usize, regret: f64, plan_time_s: f64) -> Row {
        Row {
            env: "e".into(),
            family: family.into(),
            trial: 0,
            planner: planner.into(),
            size,
            status: "ok".into(),
            timed_out: false,
            plan_time_s,
            expected_size: 0.5,
            expected_size_se: 0.01,
            exact_size: 0.49,
            planner_size: 0.4,
            regret,
            eval_samples: 1,
            plan: "S G".into(),
            start_x_m: 0.0,
            start_y_m: 0.0,
            goal_x_m: 1.0,
            goal_y_m: 1.0,
        }
    }

    /// The value of attribute `name` in one SVG tag's text.
    fn attr(tag: &str, name: &str) -> Option<f64> {
        let key = format!(" {name}=\"");
        let rest = &tag[tag.find(&key)? + key.len()..];
        rest[..rest.find('"')?].parse().ok()
    }

    #[test]
    fn box_plot_draws_one_box_per_planner_and_size_with_the_median_inside() {
        // brule at sizes 1 and 2, optimistic at size 1; regrets 0..-4 so quartiles are known.
        let mut rows = Vec::new();
        for (planner, size, offset) in [
            ("brule", 1, 0.0),
            ("brule", 2, -1.0),
            ("optimistic", 1, -2.0),
        ] {
            for k in 0..5 {
                rows.push(row(
                    "f",
                    planner,
                    size,
                    offset - k as f64,
                    0.01 * (k + 1) as f64,
                ));
            }
        }
        // Not drawn: another family, a failed row, an unknown planner.
        rows.push(row("g", "brule_e", 1, 0.0, 0.1));
        let mut failed = row("f", "brule_e", 1, 0.0, 0.1);
        failed.status = "error".into();
        rows.push(failed);
        rows.push(row("f", "mystery", 1, 0.0, 0.1));
        let svg = box_plot("Regret & <f>", &rows, Some("f"), Measure::Regret);
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{svg}"
        );
        assert_eq!(svg.matches("<svg").count(), 1);
        assert!(
            svg.contains("Regret &amp; &lt;f&gt;"),
            "title escaped: {svg}"
        );
        assert!(!svg.contains("<f>"));
        assert!(svg.contains("regret (plan mass - privileged mass)"));
        assert!(svg.contains("planner size (BRULE components K, BRULE-E samples N)"));
        for legend in ["BRULE", "BRULE-E", "Optimistic BRM"] {
            assert!(svg.contains(&format!(">\n{legend}\n</text>")), "{legend}");
        }
        // Filled boxes: one per (planner, size) with data, in the planner's colour.
        let boxes: Vec<&str> = svg
            .lines()
            .filter(|l| l.starts_with("<rect") && l.contains(r#"opacity="0.35""#))
            .collect();
        assert_eq!(boxes.len(), 3, "{svg}");
        assert_eq!(boxes.iter().filter(|b| b.contains("#1F77B4")).count(), 2);
        assert_eq!(boxes.iter().filter(|b| b.contains("#2CA02C")).count(), 1);
        // Medians: a bold line per box, inside its box vertically.
        let medians: Vec<&str> = svg
            .lines()
            .filter(|l| l.starts_with("<polyline") && l.contains(r#"stroke-width="3""#))
            .collect();
        assert_eq!(medians.len(), 3);
        let median_y = |m: &str| -> f64 {
            let pts = m.split("points=\"").nth(1).unwrap();
            pts.split(',')
                .nth(1)
                .unwrap()
                .split(' ')
                .next()
                .unwrap()
                .parse()
                .unwrap()
        };
        for (b, m) in boxes.iter().zip(&medians) {
            let (top, h) = (attr(b, "y").unwrap(), attr(b, "height").unwrap());
            let y = median_y(m);
            // Quartiles -1 and -3 around median -2 (offset 0): the median is mid-box.
            assert!(y > top && y < top + h, "{b} {m}");
        }
        // brule at size 1 has quartiles (-3, -1); at size 2 one lower: its box sits lower.
        assert!(attr(boxes[1], "y").unwrap() > attr(boxes[0], "y").unwrap());
        let time = box_plot("t", &rows, None, Measure::PlanTime);
        assert!(time.contains("planning time (s, log scale)"));
        assert!(
            time.contains(">\n1e-2\n</text>") && time.contains(">\n1e-1\n</text>"),
            "{time}"
        );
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
