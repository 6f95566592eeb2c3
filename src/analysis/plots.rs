//! Plots of an analysis, each as SVG and PNG (plotters; text in the embedded DejaVu Sans so no
//! system font is needed):
//! - `trajectories.svg`: each run's reference trajectory over the map, coloured by planner,
//!   the first plan dashed and every plan a replanning run switched to after it in short
//!   dashes, start (triangle) and goal (cross), landmarks marked present (filled) or
//!   absent in some run (hollow, red), with a legend for each;
//! - `cross_track.svg`: cross-track error against arc length, one panel per planner, every run
//!   thin, the mean across runs bold and the mean +- 2 sigma band shaded;
//! - `goal_error.svg`: box plots per planner of the goal error against the re-estimate and, in
//!   simulation, the true goal error (box = quartiles, whiskers = the extreme values within
//!   1.5 IQR, every run a dot), with a line at the goal tolerance;
//! - `nees.svg`: NEES of the online estimate over time (against the truth where logged, else
//!   the re-estimate), log scale, with the chi-square(3) 95 % bounds;
//! - `nis.svg`: the windowed NIS of the range/bearing updates (the check without truth), with
//!   the 95 % interval of a window's mean.
//!
//! Every title names the condition ([`condition_label`]: planners, absence mode, and what the
//! caller adds, e.g. the trial's drift scale).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::stats::percentile_sorted;
use super::{AnalysisError, PlannerSummary, RunAnalysis};
use crate::runlog::LandmarkInfo;

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

fn color(i: usize) -> RGBColor {
    PALETTE.get(i % PALETTE.len()).copied().unwrap_or(BLACK)
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> AnalysisError {
    AnalysisError::Output {
        path: path.to_path_buf(),
        message: format!("plotting: {e}"),
    }
}

fn planner_index(planners: &[PlannerSummary], name: &str) -> usize {
    planners.iter().position(|p| p.planner == name).unwrap_or(0)
}

fn padded(lo: f64, hi: f64, frac: f64, min_span: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() && lo <= hi {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let span = (hi - lo).max(min_span);
    let mid = 0.5 * (lo + hi);
    (mid - span * (0.5 + frac), mid + span * (0.5 + frac))
}

/// The condition of a set of runs for titles: the planners, then `condition` when the caller
/// gives one (a trial names its absence mode and drift scale), else the absence modes seen in
/// the runs (`absence: ignore list`).
pub fn condition_label(runs: &[RunAnalysis], condition: Option<&str>) -> String {
    let mut planners: Vec<&str> = Vec::new();
    let mut modes: Vec<&str> = Vec::new();
    for r in runs {
        if !planners.contains(&r.planner.as_str()) {
            planners.push(&r.planner);
        }
        if !modes.contains(&r.absence_mode()) {
            modes.push(r.absence_mode());
        }
    }
    let rest = condition.map_or_else(|| format!("absence: {}", modes.join(", ")), str::to_string);
    format!("planners {}; {rest}", planners.join(", "))
}

/// Writes the five plots; returns their paths. `condition` goes into every title.
pub fn write_plots(
    out_dir: &Path,
    runs: &[RunAnalysis],
    planners: &[PlannerSummary],
    landmarks: &[LandmarkInfo],
    condition: &str,
) -> Result<Vec<PathBuf>, AnalysisError> {
    crate::fonts::register_plot_font();
    let mut out = Vec::new();
    let (tsize, bounds) = trajectories_size(runs, landmarks);
    let csize = (1000, 320 * planners.len().max(1) as u32);
    let gsize = (260 * planners.len().max(1) as u32 + 300, 500);
    let nsize = (1000, 420);
    for ext in ["svg", "png"] {
        let a = out_dir.join(format!("trajectories.{ext}"));
        let b = out_dir.join(format!("cross_track.{ext}"));
        let c = out_dir.join(format!("goal_error.{ext}"));
        let d = out_dir.join(format!("nees.{ext}"));
        let e = out_dir.join(format!("nis.{ext}"));
        if ext == "svg" {
            let area = SVGBackend::new(&a, tsize).into_drawing_area();
            trajectories(&a, &area, bounds, runs, planners, landmarks, condition)?;
            let area = SVGBackend::new(&b, csize).into_drawing_area();
            cross_track(&b, &area, runs, planners, condition)?;
            let area = SVGBackend::new(&c, gsize).into_drawing_area();
            goal_error(&c, &area, runs, planners, condition)?;
            let area = SVGBackend::new(&d, nsize).into_drawing_area();
            nees(&d, &area, runs, planners, condition)?;
            let area = SVGBackend::new(&e, nsize).into_drawing_area();
            nis(&e, &area, runs, planners, condition)?;
        } else {
            let area = BitMapBackend::new(&a, tsize).into_drawing_area();
            trajectories(&a, &area, bounds, runs, planners, landmarks, condition)?;
            let area = BitMapBackend::new(&b, csize).into_drawing_area();
            cross_track(&b, &area, runs, planners, condition)?;
            let area = BitMapBackend::new(&c, gsize).into_drawing_area();
            goal_error(&c, &area, runs, planners, condition)?;
            let area = BitMapBackend::new(&d, nsize).into_drawing_area();
            nees(&d, &area, runs, planners, condition)?;
            let area = BitMapBackend::new(&e, nsize).into_drawing_area();
            nis(&e, &area, runs, planners, condition)?;
        }
        out.extend([a, b, c, d, e]);
    }
    Ok(out)
}

type Area<'a, DB> = DrawingArea<DB, plotters::coord::Shift>;
type Bounds = ((f64, f64), (f64, f64));

/// Landmark presence over all runs: present in every run, absent in every run, or mixed.
fn landmark_style(l: &LandmarkInfo, runs: &[RunAnalysis]) -> (bool, bool) {
    let absent_somewhere = runs
        .iter()
        .any(|r| r.absent_tag_ids.contains(&l.tag_id) || r.ignored_tag_ids.contains(&l.tag_id))
        || !l.present;
    let present_somewhere = runs.iter().any(|r| r.present_tag_ids.contains(&l.tag_id)) || l.present;
    (present_somewhere, absent_somewhere)
}

/// The node positions of the plans a run switched to after its first (none without replans).
fn later_plans(r: &RunAnalysis) -> impl Iterator<Item = &[[f64; 2]]> {
    r.followed_plans.iter().skip(1).map(|p| p.xy_m.as_slice())
}

/// Pixel size and axis bounds of the trajectory plot (equal scales, 1000 px on the long side).
fn trajectories_size(runs: &[RunAnalysis], landmarks: &[LandmarkInfo]) -> ((u32, u32), Bounds) {
    let xs = runs
        .iter()
        .flat_map(|r| {
            r.reference_trajectory
                .iter()
                .map(|p| p.map_from_robot.translation.vector.x)
                .chain(r.plan_xy_m.iter().map(|p| p[0]))
                .chain(later_plans(r).flat_map(|p| p.iter().map(|q| q[0])))
        })
        .chain(landmarks.iter().map(|l| l.x_m));
    let ys = runs
        .iter()
        .flat_map(|r| {
            r.reference_trajectory
                .iter()
                .map(|p| p.map_from_robot.translation.vector.y)
                .chain(r.plan_xy_m.iter().map(|p| p[1]))
                .chain(later_plans(r).flat_map(|p| p.iter().map(|q| q[1])))
        })
        .chain(landmarks.iter().map(|l| l.y_m));
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (y0, y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (x0, x1) = padded(x0, x1, 0.05, 2.0);
    let (y0, y1) = padded(y0, y1, 0.05, 2.0);
    // Equal axis scales: 1000 px for the larger span.
    let scale = 1000.0 / (x1 - x0).max(y1 - y0);
    let w = ((x1 - x0) * scale) as u32 + 120;
    let h = ((y1 - y0) * scale) as u32 + 100;
    ((w, h), ((x0, x1), (y0, y1)))
}

fn trajectories<DB: DrawingBackend>(
    path: &Path,
    root: &Area<'_, DB>,
    bounds: Bounds,
    runs: &[RunAnalysis],
    planners: &[PlannerSummary],
    landmarks: &[LandmarkInfo],
    condition: &str,
) -> Result<(), AnalysisError>
where
    DB::ErrorType: 'static,
{
    let ((x0, x1), (y0, y1)) = bounds;
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("Trajectories (reference = offline re-estimate), {condition}"),
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| plot_err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| plot_err(path, e))?;
    let mut labelled: Vec<String> = Vec::new();
    let mut marks_labelled = false;
    let mut replans_labelled = false;
    for r in runs {
        let c = color(planner_index(planners, &r.planner));
        let plan: Vec<(f64, f64)> = r.plan_xy_m.iter().map(|p| (p[0], p[1])).collect();
        let start = plan.first().copied();
        let plan_series = chart
            .draw_series(DashedLineSeries::new(
                plan,
                6,
                4,
                c.mix(0.6).stroke_width(1),
            ))
            .map_err(|e| plot_err(path, e))?;
        if !marks_labelled {
            plan_series.label("plan (dashed)").legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.6).stroke_width(1))
            });
        }
        for later in later_plans(r) {
            let points: Vec<(f64, f64)> = later.iter().map(|p| (p[0], p[1])).collect();
            let series = chart
                .draw_series(DashedLineSeries::new(
                    points,
                    2,
                    3,
                    c.mix(0.9).stroke_width(2),
                ))
                .map_err(|e| plot_err(path, e))?;
            if !replans_labelled {
                replans_labelled = true;
                series
                    .label("replan followed (short dashes)")
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 4, y)], BLACK.mix(0.9).stroke_width(2))
                    });
            }
        }
        if let Some(st) = start {
            let s = chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    st,
                    8,
                    BLACK.stroke_width(2),
                )))
                .map_err(|e| plot_err(path, e))?;
            if !marks_labelled {
                s.label("start")
                    .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, BLACK.stroke_width(2)));
            }
        }
        let traj: Vec<(f64, f64)> = r
            .reference_trajectory
            .iter()
            .map(|p| {
                let t = p.map_from_robot.translation.vector;
                (t.x, t.y)
            })
            .collect();
        let series = chart
            .draw_series(LineSeries::new(traj, c.mix(0.8).stroke_width(2)))
            .map_err(|e| plot_err(path, e))?;
        if !labelled.contains(&r.planner) {
            labelled.push(r.planner.clone());
            series.label(r.planner.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
            });
        }
        let g = (r.goal_xy_m[0], r.goal_xy_m[1]);
        let goal = chart
            .draw_series(std::iter::once(Cross::new(g, 8, BLACK.stroke_width(2))))
            .map_err(|e| plot_err(path, e))?;
        if !marks_labelled {
            goal.label("goal")
                .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(2)));
            marks_labelled = true;
        }
    }
    for l in landmarks {
        let (present, absent) = landmark_style(l, runs);
        let p = (l.x_m, l.y_m);
        let style = if absent {
            RED.stroke_width(2)
        } else {
            GREEN.mix(0.8).filled()
        };
        chart
            .draw_series(std::iter::once(Circle::new(p, 6, style)))
            .map_err(|e| plot_err(path, e))?;
        let label = match (present, absent) {
            (true, true) => format!("{} (present in some runs)", l.tag_id),
            (false, true) => format!("{} (absent)", l.tag_id),
            _ => l.tag_id.to_string(),
        };
        chart
            .draw_series(std::iter::once(Text::new(
                label,
                (l.x_m + 0.15, l.y_m + 0.15),
                ("sans-serif", 12),
            )))
            .map_err(|e| plot_err(path, e))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| plot_err(path, e))?;
    root.present().map_err(|e| plot_err(path, e))
}

fn cross_track<DB: DrawingBackend>(
    path: &Path,
    root: &Area<'_, DB>,
    runs: &[RunAnalysis],
    planners: &[PlannerSummary],
    condition: &str,
) -> Result<(), AnalysisError>
where
    DB::ErrorType: 'static,
{
    let panels = planners.len().max(1);
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let areas = root.split_evenly((panels, 1));
    let all: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.cross_track_m.iter().copied())
        .chain(planners.iter().flat_map(|p| {
            p.band_mean_m
                .iter()
                .zip(&p.band_std_m)
                .flat_map(|(m, s)| [m + 2.0 * s, m - 2.0 * s])
        }))
        .filter(|v| v.is_finite())
        .collect();
    let ymax = all.iter().fold(0.1f64, |a, v| a.max(v.abs())) * 1.1;
    for (i, (p, area)) in planners.iter().zip(areas.iter()).enumerate() {
        let c = color(i);
        let smax = runs
            .iter()
            .filter(|r| r.planner == p.planner)
            .flat_map(|r| r.sample_arc_length_m.last().copied())
            .fold(1.0f64, f64::max);
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "{}: cross-track error (mean ± 2σ over {} runs; + = left of path), {condition}",
                    p.planner, p.runs
                ),
                ("sans-serif", 15),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..smax, -ymax..ymax)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("distance along path (m)")
            .y_desc("cross-track (m)")
            .draw()
            .map_err(|e| plot_err(path, e))?;
        let band: Vec<(f64, f64)> = p
            .band_arc_length_m
            .iter()
            .zip(p.band_mean_m.iter().zip(&p.band_std_m))
            .map(|(s, (m, sd))| (*s, m + 2.0 * sd))
            .chain(
                p.band_arc_length_m
                    .iter()
                    .zip(p.band_mean_m.iter().zip(&p.band_std_m))
                    .rev()
                    .map(|(s, (m, sd))| (*s, m - 2.0 * sd)),
            )
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(band, c.mix(0.2).filled())))
            .map_err(|e| plot_err(path, e))?;
        for r in runs.iter().filter(|r| r.planner == p.planner) {
            chart
                .draw_series(LineSeries::new(
                    r.sample_arc_length_m
                        .iter()
                        .copied()
                        .zip(r.cross_track_m.iter().copied()),
                    c.mix(0.45).stroke_width(1),
                ))
                .map_err(|e| plot_err(path, e))?;
        }
        chart
            .draw_series(LineSeries::new(
                p.band_arc_length_m
                    .iter()
                    .copied()
                    .zip(p.band_mean_m.iter().copied()),
                c.stroke_width(3),
            ))
            .map_err(|e| plot_err(path, e))?;
        chart
            .draw_series(LineSeries::new([(0.0, 0.0), (smax, 0.0)], BLACK.mix(0.5)))
            .map_err(|e| plot_err(path, e))?;
    }
    root.present().map_err(|e| plot_err(path, e))
}

/// Quartiles and whiskers of a sample (Tukey: whiskers at the extreme data within 1.5 IQR).
pub fn box_stats(values: &[f64]) -> Option<[f64; 5]> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q1 = percentile_sorted(&v, 0.25);
    let q2 = percentile_sorted(&v, 0.5);
    let q3 = percentile_sorted(&v, 0.75);
    let iqr = q3 - q1;
    let lo = v
        .iter()
        .copied()
        .find(|x| *x >= q1 - 1.5 * iqr)
        .unwrap_or(q1);
    let hi = v
        .iter()
        .rev()
        .copied()
        .find(|x| *x <= q3 + 1.5 * iqr)
        .unwrap_or(q3);
    Some([lo, q1, q2, q3, hi])
}

fn goal_error<DB: DrawingBackend>(
    path: &Path,
    root: &Area<'_, DB>,
    runs: &[RunAnalysis],
    planners: &[PlannerSummary],
    condition: &str,
) -> Result<(), AnalysisError>
where
    DB::ErrorType: 'static,
{
    let n = planners.len().max(1);
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let true_errors = |p: &PlannerSummary| -> Vec<f64> {
        runs.iter()
            .filter(|r| r.planner == p.planner)
            .filter_map(|r| r.goal_error_true_m)
            .collect()
    };
    let tolerance = runs.iter().find_map(|r| r.goal_tolerance_m);
    let ymax = planners
        .iter()
        .flat_map(|p| p.goal_errors_m.iter().copied().chain(true_errors(p)))
        .chain(tolerance)
        .filter(|v| v.is_finite())
        .fold(0.1f64, f64::max)
        * 1.15;
    let names: Vec<String> = planners.iter().map(|p| p.planner.clone()).collect();
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("Goal error per planner, {condition}"),
            ("sans-serif", 16),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..ymax)
        .map_err(|e| plot_err(path, e))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc("|final position - goal| (m)")
        .draw()
        .map_err(|e| plot_err(path, e))?;
    let mut legend = [false; 2];
    for (i, p) in planners.iter().enumerate() {
        let c = color(i);
        let truth = true_errors(p);
        // Against the re-estimate on the left (filled), the true error on the right (hatched
        // look: outline only), each at a quarter of the slot.
        for (k, (values, label, filled)) in [
            (&p.goal_errors_m, "vs re-estimate (filled)", true),
            (&truth, "true (outline)", false),
        ]
        .into_iter()
        .enumerate()
        {
            let Some([lo, q1, q2, q3, hi]) = box_stats(values) else {
                continue;
            };
            let x = i as f64 + if k == 0 { -0.2 } else { 0.2 };
            let hw = 0.15;
            let fill = if filled {
                c.mix(0.35).filled()
            } else {
                WHITE.filled()
            };
            let boxes = chart
                .draw_series([
                    Rectangle::new([(x - hw, q1), (x + hw, q3)], fill),
                    Rectangle::new([(x - hw, q1), (x + hw, q3)], c.stroke_width(2)),
                ])
                .map_err(|e| plot_err(path, e))?;
            if let Some(done) = legend.get_mut(k)
                && !*done
            {
                *done = true;
                let swatch = if filled {
                    BLACK.mix(0.35).filled()
                } else {
                    BLACK.stroke_width(1)
                };
                boxes
                    .label(label)
                    .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], swatch));
            }
            chart
                .draw_series([
                    PathElement::new(vec![(x - hw, q2), (x + hw, q2)], c.stroke_width(3)),
                    PathElement::new(vec![(x, q3), (x, hi)], c.stroke_width(1)),
                    PathElement::new(vec![(x, q1), (x, lo)], c.stroke_width(1)),
                    PathElement::new(
                        vec![(x - hw / 2.0, hi), (x + hw / 2.0, hi)],
                        c.stroke_width(1),
                    ),
                    PathElement::new(
                        vec![(x - hw / 2.0, lo), (x + hw / 2.0, lo)],
                        c.stroke_width(1),
                    ),
                ])
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(values.iter().enumerate().map(|(j, v)| {
                    Circle::new(
                        (x - 0.08 + 0.16 * (j as f64 + 0.5) / values.len() as f64, *v),
                        3,
                        BLACK.filled(),
                    )
                }))
                .map_err(|e| plot_err(path, e))?;
        }
    }
    if let Some(tol) = tolerance {
        chart
            .draw_series(DashedLineSeries::new(
                [(-0.5, tol), (n as f64 - 0.5, tol)],
                8,
                5,
                RED.stroke_width(2),
            ))
            .map_err(|e| plot_err(path, e))?
            .label(format!("goal tolerance {tol:.2} m"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| plot_err(path, e))?;
    root.present().map_err(|e| plot_err(path, e))
}

/// NEES of every run's online estimate over time since its first estimate (against the truth
/// where logged, else the re-estimate), log scale, with the chi-square(3) 95 % bounds.
fn nees<DB: DrawingBackend>(
    path: &Path,
    root: &Area<'_, DB>,
    runs: &[RunAnalysis],
    planners: &[PlannerSummary],
    condition: &str,
) -> Result<(), AnalysisError>
where
    DB::ErrorType: 'static,
{
    let series: Vec<(&str, Vec<(f64, f64)>)> = runs
        .iter()
        .map(|r| {
            let s = r
                .nees_series_vs_truth
                .as_ref()
                .unwrap_or(&r.nees_series_vs_reference);
            (r.planner.as_str(), since_first(&s.stamp_s, &s.nees))
        })
        .collect();
    let against = if runs.iter().any(|r| r.nees_series_vs_truth.is_some()) {
        "truth"
    } else {
        "re-estimate"
    };
    let bounds = super::pose_error::chi_square_bounds(3.0, 0.05).unwrap_or((0.216, 9.348));
    let chart = SeriesChart {
        title: format!("NEES of the online estimate vs {against} (3 dof), {condition}"),
        y_desc: "NEES",
        bounds,
        bound_label: "chi-square(3)",
    };
    chart.draw(path, root, planners, &series)
}

/// The NIS of every run's range/bearing updates (the re-estimate's: the same filter on the same
/// inputs), as the mean over a sliding window of
/// [`DEFAULT_NIS_WINDOW`](crate::estimation::consistency::DEFAULT_NIS_WINDOW) updates (what the
/// online check watches), with the 95 % interval of such a mean when the noise model fits.
fn nis<DB: DrawingBackend>(
    path: &Path,
    root: &Area<'_, DB>,
    runs: &[RunAnalysis],
    planners: &[PlannerSummary],
    condition: &str,
) -> Result<(), AnalysisError>
where
    DB::ErrorType: 'static,
{
    use crate::estimation::consistency::{DEFAULT_NIS_WINDOW, mean_chi_square_interval};
    let w = DEFAULT_NIS_WINDOW;
    let series: Vec<(&str, Vec<(f64, f64)>)> = runs
        .iter()
        .map(|r| {
            let v = &r.nis.nis;
            let means: Vec<f64> = v
                .windows(w)
                .map(|x| x.iter().sum::<f64>() / w as f64)
                .collect();
            let stamps: Vec<f64> = r.nis.stamp_s.iter().skip(w - 1).copied().collect();
            (r.planner.as_str(), since_first(&stamps, &means))
        })
        .collect();
    let chart = SeriesChart {
        title: format!("NIS of the range/bearing updates, mean of {w} (2 dof), {condition}"),
        y_desc: "windowed NIS",
        bounds: mean_chi_square_interval(2.0, w, 0.05).unwrap_or((1.5, 2.6)),
        bound_label: "mean of chi-square(2)",
    };
    chart.draw(path, root, planners, &series)
}

/// `(t - t0, v)` pairs from the first stamp on.
fn since_first(stamps: &[f64], values: &[f64]) -> Vec<(f64, f64)> {
    let t0 = stamps.first().copied().unwrap_or(0.0);
    stamps
        .iter()
        .zip(values)
        .map(|(t, v)| (t - t0, *v))
        .collect()
}

/// A consistency statistic over time, one line per run coloured by planner, log scale, with
/// the two-sided 95 % bounds a consistent filter stays within.
struct SeriesChart {
    title: String,
    y_desc: &'static str,
    bounds: (f64, f64),
    bound_label: &'static str,
}

impl SeriesChart {
    fn draw<DB: DrawingBackend>(
        &self,
        path: &Path,
        root: &Area<'_, DB>,
        planners: &[PlannerSummary],
        series: &[(&str, Vec<(f64, f64)>)],
    ) -> Result<(), AnalysisError>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let (lower, upper) = self.bounds;
        let tmax = series
            .iter()
            .filter_map(|(_, s)| s.last().map(|p| p.0))
            .fold(1.0f64, f64::max);
        let (vmin, vmax) = series
            .iter()
            .flat_map(|(_, s)| s.iter().map(|p| p.1))
            .filter(|v| v.is_finite() && *v > 0.0)
            .fold((lower, upper), |(a, b), v| (a.min(v), b.max(v)));
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..tmax, ((vmin * 0.5).max(1e-6)..vmax * 2.0).log_scale())
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("time since the first value (s)")
            .y_desc(self.y_desc)
            .draw()
            .map_err(|e| plot_err(path, e))?;
        let mut labelled: Vec<&str> = Vec::new();
        for (planner, s) in series {
            if s.is_empty() {
                continue;
            }
            let c = color(planner_index(planners, planner));
            let line = chart
                .draw_series(LineSeries::new(
                    s.iter().filter(|p| p.1 > 0.0).copied(),
                    c.mix(0.7).stroke_width(1),
                ))
                .map_err(|e| plot_err(path, e))?;
            if !labelled.contains(planner) {
                labelled.push(planner);
                line.label(planner.to_string()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
                });
            }
        }
        for (b, name) in [(lower, "2.5 %"), (upper, "97.5 %")] {
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, b), (tmax, b)],
                    8,
                    5,
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| plot_err(path, e))?
                .label(format!("{} {name}: {b:.2}", self.bound_label))
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| plot_err(path, e))?;
        root.present().map_err(|e| plot_err(path, e))
    }
}
