//! The map file schema (what the YAML says, before validation) and its deterministic writer.
//!
//! Every struct rejects unknown keys. The meaning, unit and default of each key is documented
//! here and, for users, in place in the shipped files under `maps/`. Validation (ids known,
//! probabilities in range, roadmap connected, ...) happens in [`super::Map::from_spec`].

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

/// A whole map file: landmarks, roadmap, evanescence groups and optional scenario defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapSpec {
    /// Short name, used in reports and pictures.
    pub name: String,
    /// Free text describing the map (default empty).
    #[serde(default)]
    pub description: String,
    /// The mapped landmarks (AprilTags). Their order fixes their `LandmarkIndex`.
    pub landmarks: Vec<LandmarkSpec>,
    /// The roadmap the planner searches.
    pub roadmap: RoadmapSpec,
    /// Which landmarks may have vanished (default: none; every landmark always present).
    #[serde(default)]
    pub lepd: LepdSpec,
    /// Default start, goal and sensing parameters for `brule plan` and the simulator.
    #[serde(default)]
    pub scenario: ScenarioSpec,
}

/// One mapped landmark.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandmarkSpec {
    /// AprilTag id (unique in the map).
    pub id: u32,
    /// Position in the map/world frame, metres (REP-103: x forward/east).
    pub x_m: f64,
    /// Position in the map/world frame, metres (y left/north).
    pub y_m: f64,
    /// Standard deviation of the mapped position, metres, same in x and y (default: exact).
    #[serde(default)]
    pub position_std_m: Option<f64>,
}

/// A point in the map/world frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    /// x, metres.
    pub x_m: f64,
    /// y, metres.
    pub y_m: f64,
}

/// The roadmap: either explicit `nodes` + `edges`, or a `grid` generator (exactly one form).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RoadmapSpec {
    /// Explicit node positions; node index = position in this list.
    #[serde(default)]
    pub nodes: Option<Vec<PointSpec>>,
    /// Undirected edges as pairs of node indices (required with `nodes`).
    #[serde(default)]
    pub edges: Option<Vec<(usize, usize)>>,
    /// A regular grid instead of explicit nodes.
    #[serde(default)]
    pub grid: Option<GridSpec>,
}

/// A regular grid roadmap; node index = `iy * nx + ix`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Lower-left node, map frame, metres.
    pub origin: PointSpec,
    /// Distance between neighbouring nodes, metres.
    pub spacing_m: f64,
    /// Number of nodes along x.
    pub nx: usize,
    /// Number of nodes along y.
    pub ny: usize,
    /// Also join diagonal neighbours (8-connected, as in the paper); default false.
    #[serde(default)]
    pub diagonals: bool,
}

/// The landmark evanescence distribution as independent groups of landmarks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LepdSpec {
    /// The groups; a landmark may be in at most one. Landmarks in none are always present.
    #[serde(default)]
    pub groups: Vec<GroupSpec>,
}

/// One group of landmarks with its own presence distribution, independent of other groups.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupSpec {
    /// Distribution kind: independent, latent, mutex or table.
    pub kind: GroupKindSpec,
    /// Landmark tag ids in the group.
    pub members: Vec<u32>,
    /// independent: probability that each member is present (one value for all members).
    #[serde(default)]
    pub p_present: Option<f64>,
    /// independent: per-member probabilities, parallel to `members` (instead of `p_present`).
    #[serde(default)]
    pub p_present_each: Option<Vec<f64>>,
    /// latent: probability that none of the members is present.
    #[serde(default)]
    pub p_no_landmarks: Option<f64>,
    /// latent: probability that a member is present, given that the group is not wiped out.
    #[serde(default)]
    pub p_present_given_any: Option<f64>,
    /// table: every possible presence pattern with its probability (unlisted patterns: 0).
    #[serde(default)]
    pub rows: Option<Vec<TableRowSpec>>,
}

/// The kind of a group's distribution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GroupKindSpec {
    /// Each member present independently with its own probability.
    Independent,
    /// With probability `p_no_landmarks` none is present; otherwise each is present
    /// independently with `p_present_given_any`.
    Latent,
    /// Exactly one member is present, chosen uniformly.
    Mutex,
    /// An explicit table over the presence patterns of a small group.
    Table,
}

impl GroupKindSpec {
    /// The name used in map files.
    pub fn as_str(self) -> &'static str {
        match self {
            GroupKindSpec::Independent => "independent",
            GroupKindSpec::Latent => "latent",
            GroupKindSpec::Mutex => "mutex",
            GroupKindSpec::Table => "table",
        }
    }
}

/// One row of a table group: exactly these members are present, with this probability.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableRowSpec {
    /// Tag ids of the present members (the other members are absent).
    pub present: Vec<u32>,
    /// Probability of this pattern, in [0, 1]; the rows of a table sum to 1.
    pub probability: f64,
}

/// Scenario defaults; command-line options override them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Start position, map frame, metres.
    #[serde(default)]
    pub start: Option<PointSpec>,
    /// Start heading, radians, counter-clockwise from +x (default 0).
    #[serde(default)]
    pub start_heading_rad: Option<f64>,
    /// Goal position, map frame, metres.
    #[serde(default)]
    pub goal: Option<PointSpec>,
    /// Maximum range at which a landmark is detected, metres.
    #[serde(default)]
    pub max_sensor_range_m: Option<f64>,
    /// Start and goal join every roadmap node strictly closer than this, metres.
    #[serde(default)]
    pub connection_radius_m: Option<f64>,
}

/// Formats an `f64` so that YAML reads back exactly the same value (Rust's shortest
/// round-trip form, always with a `.` or an exponent so it stays a float).
fn num(x: f64) -> String {
    format!("{x:?}")
}

fn point(p: &PointSpec) -> String {
    format!("{{x_m: {}, y_m: {}}}", num(p.x_m), num(p.y_m))
}

fn id_list(ids: &[u32]) -> String {
    let parts: Vec<String> = ids.iter().map(u32::to_string).collect();
    format!("[{}]", parts.join(", "))
}

impl MapSpec {
    /// Writes the map as YAML that [`super::Map::parse`] reads back to an equal spec. The
    /// output depends only on the spec (no time stamps, no hash-map order): equal specs give
    /// byte-identical text.
    pub fn to_yaml(&self) -> String {
        let mut s = String::new();
        // `write!` into a String cannot fail; the results are ignored deliberately.
        let _ = writeln!(
            s,
            "# brule map (written by brule; every key is documented in maps/mutex-stress.yaml)"
        );
        let _ = writeln!(s, "name: {}", quoted(&self.name));
        let _ = writeln!(s, "description: {}", quoted(&self.description));
        if self.landmarks.is_empty() {
            let _ = writeln!(s, "landmarks: []");
        } else {
            let _ = writeln!(s, "landmarks:");
        }
        for l in &self.landmarks {
            let _ = write!(
                s,
                "  - {{id: {}, x_m: {}, y_m: {}",
                l.id,
                num(l.x_m),
                num(l.y_m)
            );
            if let Some(std) = l.position_std_m {
                let _ = write!(s, ", position_std_m: {}", num(std));
            }
            let _ = writeln!(s, "}}");
        }
        let _ = writeln!(s, "roadmap:");
        if let Some(g) = &self.roadmap.grid {
            let _ = writeln!(s, "  grid:");
            let _ = writeln!(s, "    origin: {}", point(&g.origin));
            let _ = writeln!(s, "    spacing_m: {}", num(g.spacing_m));
            let _ = writeln!(s, "    nx: {}", g.nx);
            let _ = writeln!(s, "    ny: {}", g.ny);
            let _ = writeln!(s, "    diagonals: {}", g.diagonals);
        }
        if let Some(nodes) = &self.roadmap.nodes {
            let _ = writeln!(s, "  nodes:{}", if nodes.is_empty() { " []" } else { "" });
            for (i, p) in nodes.iter().enumerate() {
                let _ = writeln!(s, "    - {}  # node {i}", point(p));
            }
        }
        if let Some(edges) = &self.roadmap.edges {
            let _ = writeln!(s, "  edges:{}", if edges.is_empty() { " []" } else { "" });
            for (a, b) in edges {
                let _ = writeln!(s, "    - [{a}, {b}]");
            }
        }
        let _ = writeln!(s, "lepd:");
        if self.lepd.groups.is_empty() {
            let _ = writeln!(s, "  groups: []");
        } else {
            let _ = writeln!(s, "  groups:");
        }
        for g in &self.lepd.groups {
            let _ = writeln!(s, "    - kind: {}", g.kind.as_str());
            let _ = writeln!(s, "      members: {}", id_list(&g.members));
            if let Some(p) = g.p_present {
                let _ = writeln!(s, "      p_present: {}", num(p));
            }
            if let Some(ps) = &g.p_present_each {
                let parts: Vec<String> = ps.iter().map(|&p| num(p)).collect();
                let _ = writeln!(s, "      p_present_each: [{}]", parts.join(", "));
            }
            if let Some(p) = g.p_no_landmarks {
                let _ = writeln!(s, "      p_no_landmarks: {}", num(p));
            }
            if let Some(p) = g.p_present_given_any {
                let _ = writeln!(s, "      p_present_given_any: {}", num(p));
            }
            if let Some(rows) = &g.rows {
                let _ = writeln!(s, "      rows:{}", if rows.is_empty() { " []" } else { "" });
                for r in rows {
                    let _ = writeln!(
                        s,
                        "        - {{present: {}, probability: {}}}",
                        id_list(&r.present),
                        num(r.probability)
                    );
                }
            }
        }
        let sc = &self.scenario;
        let _ = writeln!(s, "scenario:");
        let mut any = false;
        if let Some(p) = &sc.start {
            let _ = writeln!(s, "  start: {}", point(p));
            any = true;
        }
        if let Some(h) = sc.start_heading_rad {
            let _ = writeln!(s, "  start_heading_rad: {}", num(h));
            any = true;
        }
        if let Some(p) = &sc.goal {
            let _ = writeln!(s, "  goal: {}", point(p));
            any = true;
        }
        if let Some(r) = sc.max_sensor_range_m {
            let _ = writeln!(s, "  max_sensor_range_m: {}", num(r));
            any = true;
        }
        if let Some(r) = sc.connection_radius_m {
            let _ = writeln!(s, "  connection_radius_m: {}", num(r));
            any = true;
        }
        if !any {
            // An empty mapping, so the key still parses as a scenario.
            s.truncate(s.len() - 1);
            let _ = writeln!(s, " {{}}");
        }
        s
    }
}

/// A YAML double-quoted scalar (JSON string syntax is a subset of YAML's).
fn quoted(text: &str) -> String {
    serde_json::to_string(text).unwrap_or_else(|_| "\"\"".to_string())
}
