//! `brule plan`: load a map, plan with BRULE, BRULE-E or the optimistic BRM, print the plan
//! (node ids and the belief at every node), optionally as JSON and as an SVG picture.
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use nalgebra::{Matrix3, Point2};
use serde::Serialize;

use crate::belief::PlanningModels;
use crate::geometry;
use crate::map::{Map, svg};
use crate::planning::{
    self, DEFAULT_BRULE_E_SAMPLES, MAX_PLANNER_SIZE, Plan, PlanNode, PlanProblem, PlannerKind,
};

/// Arguments of `brule plan`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The map file (see maps/mutex-stress.yaml for the format). Default: the --launch
    /// config's map.
    #[arg(long, required_unless_present = "launch")]
    pub map: Option<PathBuf>,
    /// Plan for the robot of this launch config, as `brule run` does: its model (`model:`,
    /// the estimator's noise), detection range, cameras' fields of view, start pose and
    /// prior, goal and planner size. Without it: the paper's simulation models and the map's
    /// scenario.
    #[arg(long)]
    pub launch: Option<PathBuf>,
    /// The planner.
    #[arg(long, value_enum, default_value_t = PlannerKind::Brule)]
    pub planner: PlannerKind,
    /// BRULE: maximum number of mixture components K (default: unbounded, exact).
    /// BRULE-E: number of sampled configurations N (default 100). Ignored by brm-optimistic.
    /// At most 100000.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=MAX_PLANNER_SIZE as u64))]
    pub size: Option<u64>,
    /// Start position `X,Y` in metres, map frame (default: the map's scenario.start).
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    pub start: Option<Point2<f64>>,
    /// Goal position `X,Y` in metres, map frame (default: the map's scenario.goal).
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    pub goal: Option<Point2<f64>>,
    /// Start heading, radians (default: the map's scenario.start_heading_rad, else 0).
    #[arg(long, allow_hyphen_values = true)]
    pub start_heading_rad: Option<f64>,
    /// Landmark detection range, metres (default: the map's scenario, else 5 m).
    #[arg(long, allow_negative_numbers = true)]
    pub max_sensor_range_m: Option<f64>,
    /// Start/goal connection radius, metres (default: the map's scenario, else 20 m).
    #[arg(long, allow_negative_numbers = true)]
    pub connection_radius_m: Option<f64>,
    /// Probability in (0, 1] that the planner's sensor model detects a present landmark in
    /// view in one step (default 1, as in the paper; below 1: expected information, the
    /// noise covariance divided by it).
    #[arg(long, allow_negative_numbers = true)]
    pub detection_probability: Option<f64>,
    /// Seed of the planner's random generator (BRULE with a bound, BRULE-E).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Wall-clock limit of the search, seconds, at most a day (default: none).
    #[arg(long, allow_negative_numbers = true)]
    pub timeout_s: Option<f64>,
    /// Print the plan as JSON on stdout instead of text.
    #[arg(long)]
    pub json: bool,
    /// Also write a picture of the roadmap, landmarks (coloured by LEPD group) and the path.
    #[arg(long)]
    pub svg: Option<PathBuf>,
}

/// Why a `--start`/`--goal` value is not a point (clap prints it after the option's name).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PointError {
    /// No comma.
    #[error("expected X,Y in metres, got `{0}`")]
    NotAPair(String),
    /// A coordinate that does not parse.
    #[error("`{0}` is not a number")]
    NotANumber(String),
    /// NaN or infinite.
    #[error("`{0}` is not finite")]
    NotFinite(String),
}

/// Parses `X,Y` (metres, map frame) into a point.
fn parse_point(text: &str) -> Result<Point2<f64>, PointError> {
    let (x, y) = text
        .split_once(',')
        .ok_or_else(|| PointError::NotAPair(text.to_string()))?;
    let parse = |s: &str| -> Result<f64, PointError> {
        let v: f64 = s
            .trim()
            .parse()
            .map_err(|_| PointError::NotANumber(s.to_string()))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(PointError::NotFinite(s.to_string()))
        }
    };
    Ok(Point2::new(parse(x)?, parse(y)?))
}

/// The belief at one plan node, as printed and as JSON.
#[derive(Debug, Serialize)]
pub struct NodeReport {
    /// "start", "goal" or the roadmap node index as a string.
    pub node: String,
    /// Roadmap node index (`None` for start and goal).
    pub index: Option<usize>,
    /// Mean position, map frame, metres.
    pub x_m: f64,
    /// Mean position, map frame, metres.
    pub y_m: f64,
    /// Mean heading, radians.
    pub heading_rad: f64,
    /// Number of mixture components.
    pub components: usize,
    /// Normalised component weights.
    pub weights: Vec<f64>,
    /// Component covariances in the robot frame (x_m, y_m, theta_rad), row-major 3x3.
    pub covariances: Vec<[[f64; 3]; 3]>,
    /// The mixture's covariance (components share the mean: sum of weight x covariance).
    pub mixture_covariance: [[f64; 3]; 3],
    /// The uncertainty metric (size, lower is better).
    pub size: f64,
    /// Natural log of the prior mass the components track (0 when exact).
    pub log_mass_tracked: f64,
}

/// The whole `brule plan` output.
#[derive(Debug, Serialize)]
pub struct PlanReport {
    /// Map file.
    pub map: String,
    /// Map name.
    pub map_name: String,
    /// Planner name.
    pub planner: String,
    /// K or N, if bounded.
    pub size: Option<usize>,
    /// Seed.
    pub seed: u64,
    /// Roadmap node indices of the path, in order (start and goal excluded).
    pub roadmap_nodes: Vec<usize>,
    /// The belief at every node, start first, goal last.
    pub nodes: Vec<NodeReport>,
    /// The planner's objective at the goal.
    pub final_size: f64,
    /// Wall time of the planner call, seconds.
    pub planning_time_s: f64,
    /// Search states expanded.
    pub expansions: usize,
    /// An unbiased evaluation of the chosen plan's expected size (exact over the presence
    /// patterns near the plan, or Monte Carlo with its standard error), beside `final_size`.
    pub evaluation: Option<planning::PlanEvaluation>,
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

fn node_name(n: &PlanNode) -> (String, Option<usize>) {
    match n {
        PlanNode::Start => ("start".to_string(), None),
        PlanNode::Goal => ("goal".to_string(), None),
        PlanNode::Node(i) => (i.to_string(), Some(*i)),
    }
}

/// Builds the report of `plan`.
pub fn report(map: &Map, planner: &str, size: Option<usize>, seed: u64, plan: &Plan) -> PlanReport {
    let nodes = plan
        .nodes
        .iter()
        .zip(&plan.beliefs)
        .map(|(n, b)| {
            let (node, index) = node_name(n);
            let mixture = b
                .weights
                .iter()
                .zip(&b.covariances)
                .fold(Matrix3::zeros(), |acc, (w, c)| acc + c * *w);
            let t = b.world_from_robot.translation.vector;
            NodeReport {
                node,
                index,
                x_m: t.x,
                y_m: t.y,
                heading_rad: b.world_from_robot.rotation.angle(),
                components: b.component_count(),
                weights: b.weights.clone(),
                covariances: b.covariances.iter().map(rows).collect(),
                mixture_covariance: rows(&mixture),
                size: b.size,
                log_mass_tracked: b.log_mass_tracked,
            }
        })
        .collect();
    PlanReport {
        map: map.file().display().to_string(),
        map_name: map.name().to_string(),
        planner: planner.to_string(),
        size,
        seed,
        roadmap_nodes: plan
            .nodes
            .iter()
            .filter_map(|n| match n {
                PlanNode::Node(i) => Some(*i),
                _ => None,
            })
            .collect(),
        nodes,
        final_size: plan.final_size,
        planning_time_s: plan.planning_time_s,
        expansions: plan.stats.expansions,
        evaluation: None,
    }
}

/// Formats the report as text for a terminal.
pub fn format_text(r: &PlanReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let path: Vec<&str> = r.nodes.iter().map(|n| n.node.as_str()).collect();
    let _ = writeln!(
        s,
        "map {} ({}), planner {}{}, seed {}",
        r.map,
        r.map_name,
        r.planner,
        r.size.map(|k| format!(" size {k}")).unwrap_or_default(),
        r.seed
    );
    let _ = writeln!(s, "plan: {}", path.join(" -> "));
    let _ = writeln!(
        s,
        "final size {:.6e}, planning time {:.3} s, {} expansions",
        r.final_size, r.planning_time_s, r.expansions
    );
    if let Some(e) = &r.evaluation {
        let _ = writeln!(
            s,
            "evaluated expected size {:.6e} +- {:.1e} ({:?}, {} configurations)",
            e.expected_size, e.standard_error, e.method, e.configurations
        );
    }
    for n in &r.nodes {
        let _ = writeln!(
            s,
            "\nnode {:>5}  at ({:8.3}, {:8.3}) m, heading {:7.4} rad   size {:.6e}",
            n.node, n.x_m, n.y_m, n.heading_rad, n.size
        );
        let shown: Vec<String> = n
            .weights
            .iter()
            .take(8)
            .map(|w| format!("{w:.4}"))
            .collect();
        let more = if n.weights.len() > 8 { ", ..." } else { "" };
        let _ = writeln!(
            s,
            "  {} component{}, weights [{}{}], log mass tracked {:.4}",
            n.components,
            if n.components == 1 { "" } else { "s" },
            shown.join(", "),
            more,
            n.log_mass_tracked
        );
        let _ = writeln!(
            s,
            "  covariance (mixture, robot frame x_m, y_m, theta_rad):"
        );
        for row in &n.mixture_covariance {
            let _ = writeln!(
                s,
                "    [{:12.6e} {:12.6e} {:12.6e}]",
                row[0], row[1], row[2]
            );
        }
    }
    s
}

/// Checks the planner overrides (distances, detection probability) and returns the timeout.
fn checked_overrides(args: &Args) -> anyhow::Result<Option<std::time::Duration>> {
    let timeout = args
        .timeout_s
        .map(|t| crate::config::seconds_arg("--timeout-s", t))
        .transpose()
        .map_err(anyhow::Error::msg)?;
    for (flag, v) in [
        ("--max-sensor-range-m", args.max_sensor_range_m),
        ("--connection-radius-m", args.connection_radius_m),
    ] {
        if let Some(v) = v {
            crate::config::distance_arg(flag, v).map_err(anyhow::Error::msg)?;
        }
    }
    if let Some(p) = args.detection_probability
        && !(p > 0.0 && p <= 1.0)
    {
        anyhow::bail!("--detection-probability must be in (0, 1], got {p}");
    }
    Ok(timeout)
}

/// Runs `brule plan`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let launch = args
        .launch
        .as_deref()
        .map(crate::runtime::Launch::load)
        .transpose()?;
    let map_path = match (&args.map, &launch) {
        (Some(m), _) => m.clone(),
        (None, Some(l)) => l.config.map.clone(),
        (None, None) => anyhow::bail!("give --map MAP or --launch CONFIG"),
    };
    let map = Map::load(&map_path)?;
    let sc = map.scenario();
    let file = map_path.display();
    // A launch's robot: its start pose, goal and prior, as `brule run` plans them.
    let (launch_start, launch_goal) = match &launch {
        Some(l) => (
            Some(crate::runtime::start_pose(l, &map)?),
            Some(crate::runtime::goal_point(l, &map)?),
        ),
        None => (None, None),
    };
    let start = args
        .start
        .or(launch_start.map(|p| Point2::from(p.translation.vector)))
        .or(sc.start)
        .with_context(|| format!("no start: give --start X,Y or scenario.start in {file}"))?;
    let goal = args
        .goal
        .or(launch_goal)
        .or(sc.goal)
        .with_context(|| format!("no goal: give --goal X,Y or scenario.goal in {file}"))?;
    let heading = args
        .start_heading_rad
        .or(launch_start.map(|p| p.rotation.angle()))
        .unwrap_or(sc.start_heading_rad);
    if !heading.is_finite() {
        anyhow::bail!("--start-heading-rad must be finite, got {heading}");
    }
    let timeout = checked_overrides(&args)?;
    let (models, start_cov) = match &launch {
        Some(l) => {
            let m = l.planning_models();
            m.validate()
                .map_err(|e| anyhow::anyhow!("{}: model: {e}", l.file.display()))?;
            eprintln!("model ({}): {}", l.file.display(), l.robot_model());
            (Some(m), crate::runtime::start_covariance(l))
        }
        None => (None, PlanningModels::default().initial_covariance()),
    };
    let mut problem = PlanProblem::on_map(
        &map,
        geometry::pose(start.x, start.y, heading),
        start_cov,
        goal,
    );
    if let Some(m) = models {
        problem = problem.with_models(m);
    }
    let problem = problem
        .with_sensor_range_m(args.max_sensor_range_m)
        .with_connection_radius_m(args.connection_radius_m)
        .with_detection_probability(args.detection_probability)
        .with_timeout(timeout);
    // `brule run` plans with the launch's planner.max_components.
    let size = args
        .size
        .map(|n| n as usize)
        .or(launch.as_ref().map(|l| l.config.planner.max_components));
    let kind = args.planner.config(size, args.seed);
    let (name, size) = match args.planner {
        PlannerKind::Brule if size.is_none() => ("brule (exact)", None),
        PlannerKind::BruleE => ("brule-e", Some(size.unwrap_or(DEFAULT_BRULE_E_SAMPLES))),
        PlannerKind::BrmOptimistic => ("brm-optimistic", None),
        k => (k.name(), size),
    };
    let plan = planning::plan(&problem, &kind)
        .with_context(|| format!("planning on {file} with {name}"))?;
    let mut rep = report(&map, name, size, args.seed, &plan);
    rep.evaluation = Some(
        planning::evaluate_plan_unbiased(&problem, &plan.nodes, &Default::default())
            .with_context(|| format!("evaluating the plan on {file}"))?,
    );
    let text = if args.json {
        format!("{}\n", serde_json::to_string_pretty(&rep)?)
    } else {
        format_text(&rep)
    };
    super::write_stdout(&text)?;
    if let Some(out) = &args.svg {
        let overlay = svg::Overlay {
            title: format!(
                "{}: {} plan {}, size {:.4}",
                map.name(),
                name,
                rep.nodes
                    .iter()
                    .map(|n| n.node.as_str())
                    .collect::<Vec<_>>()
                    .join("-"),
                rep.final_size
            ),
            start: Some(start),
            goal: Some(goal),
            path: plan.waypoints.clone(),
            sensor_range_m: Some(problem.models.max_sensor_range_m),
        };
        std::fs::write(out, svg::render(&map, &overlay))
            .with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_parse_and_bad_ones_are_explained() {
        assert_eq!(parse_point("1.5,-2").unwrap(), Point2::new(1.5, -2.0));
        assert_eq!(parse_point(" 3 , 4 ").unwrap(), Point2::new(3.0, 4.0));
        assert_eq!(
            parse_point("1.5").unwrap_err(),
            PointError::NotAPair("1.5".into())
        );
        assert!(parse_point("1.5").unwrap_err().to_string().contains("X,Y"));
        assert_eq!(
            parse_point("a,2").unwrap_err(),
            PointError::NotANumber("a".into())
        );
        assert!(
            parse_point("inf,2")
                .unwrap_err()
                .to_string()
                .contains("not finite")
        );
    }
}
