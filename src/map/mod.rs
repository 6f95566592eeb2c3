//! Map files: the landmarks, the roadmap and the landmark evanescence groups of one
//! environment, loaded from YAML (`maps/*.yaml`) and validated once.
//!
//! What flows in: a YAML file (schema in [`spec`], documented key by key in the shipped
//! `maps/mutex-stress.yaml`), or a [`MapSpec`] built in code (the experiment generator).
//! What flows out: a [`Map`] with landmarks in index order (the index is the
//! [`LandmarkIndex`] every other module uses), their positions, tag id <-> index lookups, the
//! [`Roadmap`], the LEPD as `Arc<dyn Lepd>`, the group list (for colouring pictures) and the
//! scenario defaults. [`Map::to_yaml`] writes a map back, byte-identically for equal input.
//!
//! Every validation error names the file and the field, e.g.
//! `maps/x.yaml: field `lepd.groups[2].members[1]`: unknown landmark id 17`.

pub mod roadmap;
pub mod spec;
pub mod svg;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::Point2;

pub use roadmap::{MAX_ROADMAP_NODES, Roadmap, RoadmapError};
pub use spec::{
    GridSpec, GroupKindSpec, GroupSpec, LandmarkSpec, LepdSpec, MapSpec, PointSpec, RoadmapSpec,
    ScenarioSpec, TableRowSpec,
};

use crate::config::{self, ConfigError};
use crate::lepd::{LandmarkIndex, LandmarkSet, Lepd};

/// Rows of a table group must sum to 1 within this tolerance (rounding in hand-written files).
pub const TABLE_SUM_TOLERANCE: f64 = 1e-9;

/// One mapped landmark, in index order.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmark {
    /// AprilTag id.
    pub id: u32,
    /// Position in the map/world frame, metres.
    pub position: Point2<f64>,
    /// Standard deviation of the mapped position, metres, if the map gives one.
    pub position_std_m: Option<f64>,
}

/// The distribution of one group, with members as landmark indices.
#[derive(Debug, Clone, PartialEq)]
pub enum GroupKind {
    /// Each member present independently; `p_present[i]` belongs to `members[i]`.
    Independent {
        /// Presence probability per member, parallel to [`LepdGroup::members`].
        p_present: Vec<f64>,
    },
    /// With probability `p_no_landmarks` no member is present; otherwise each member is
    /// present independently with probability `p_present_given_any`.
    Latent {
        /// Probability that the whole group is gone.
        p_no_landmarks: f64,
        /// Presence probability of a member when the group is not gone.
        p_present_given_any: f64,
    },
    /// Exactly one member present, uniformly.
    Mutex,
    /// Explicit probabilities of presence patterns (sets of present members); unlisted
    /// patterns have probability 0.
    Table {
        /// (present members, probability); the probabilities sum to 1.
        rows: Vec<(LandmarkSet, f64)>,
    },
}

impl GroupKind {
    /// The kind's name as written in map files.
    pub fn name(&self) -> &'static str {
        match self {
            GroupKind::Independent { .. } => "independent",
            GroupKind::Latent { .. } => "latent",
            GroupKind::Mutex => "mutex",
            GroupKind::Table { .. } => "table",
        }
    }
}

/// One LEPD group: its kind and its members (landmark indices, in file order).
#[derive(Debug, Clone, PartialEq)]
pub struct LepdGroup {
    /// The group's distribution.
    pub kind: GroupKind,
    /// Member landmark indices.
    pub members: Vec<LandmarkIndex>,
}

impl LepdGroup {
    /// The members as a set.
    pub fn member_set(&self) -> LandmarkSet {
        self.members.iter().copied().collect()
    }
}

/// Scenario defaults from the map file (each `None` when the file does not say).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scenario {
    /// Start position, map frame, metres.
    pub start: Option<Point2<f64>>,
    /// Start heading, radians (0 if not given).
    pub start_heading_rad: f64,
    /// Goal position, map frame, metres.
    pub goal: Option<Point2<f64>>,
    /// Maximum landmark detection range, metres.
    pub max_sensor_range_m: Option<f64>,
    /// Radius joining start and goal to roadmap nodes, metres.
    pub connection_radius_m: Option<f64>,
}

/// A validated map.
#[derive(Debug, Clone)]
pub struct Map {
    spec: MapSpec,
    file: PathBuf,
    landmarks: Vec<Landmark>,
    positions: Vec<Point2<f64>>,
    index_of_id: BTreeMap<u32, LandmarkIndex>,
    group_of: Vec<Option<usize>>,
    roadmap: Roadmap,
    groups: Vec<LepdGroup>,
    lepd: Arc<dyn Lepd>,
    scenario: Scenario,
}

impl Map {
    /// Loads and validates a map file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let spec: MapSpec = config::load_yaml(path)?;
        Self::from_spec(spec, path)
    }

    /// Parses and validates YAML text; `file` is used in error messages only.
    pub fn parse(text: &str, file: &Path) -> Result<Self, ConfigError> {
        let spec: MapSpec = config::parse_yaml(text, file)?;
        Self::from_spec(spec, file)
    }

    /// Validates a spec built in code or parsed; `file` names it in error messages.
    pub fn from_spec(spec: MapSpec, file: &Path) -> Result<Self, ConfigError> {
        let landmarks = validate_landmarks(&spec, file)?;
        config::check_unique_ids(file, landmarks.iter().map(|l| l.id), |i| {
            format!("landmarks[{i}].id")
        })?;
        let index_of_id: BTreeMap<u32, usize> = landmarks
            .iter()
            .enumerate()
            .map(|(i, l)| (l.id, i))
            .collect();
        let roadmap = build_roadmap(&spec.roadmap, file)?;
        let (groups, group_of) = validate_groups(&spec.lepd, &index_of_id, landmarks.len(), file)?;
        let lepd = build_lepd(&groups).map_err(|e| {
            ConfigError::invalid(file, "lepd.groups", format!("cannot build the LEPD: {e}"))
        })?;
        let scenario = validate_scenario(&spec.scenario, file)?;
        let positions = landmarks.iter().map(|l| l.position).collect();
        Ok(Self {
            spec,
            file: file.to_path_buf(),
            landmarks,
            positions,
            index_of_id,
            group_of,
            roadmap,
            groups,
            lepd,
            scenario,
        })
    }

    /// The map's name.
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// The map's description.
    pub fn description(&self) -> &str {
        &self.spec.description
    }

    /// The file the map came from (or the name given to [`Map::from_spec`]).
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// Landmarks in index order.
    pub fn landmarks(&self) -> &[Landmark] {
        &self.landmarks
    }

    /// Landmark positions in index order, map/world frame, metres (what the planner takes).
    pub fn landmark_positions(&self) -> &[Point2<f64>] {
        &self.positions
    }

    /// The index of the landmark with tag `id`.
    pub fn index_of_id(&self, id: u32) -> Option<LandmarkIndex> {
        self.index_of_id.get(&id).copied()
    }

    /// The tag id of landmark `index`.
    pub fn id_of_index(&self, index: LandmarkIndex) -> Option<u32> {
        self.landmarks.get(index).map(|l| l.id)
    }

    /// The roadmap.
    pub fn roadmap(&self) -> &Roadmap {
        &self.roadmap
    }

    /// The LEPD groups in file order.
    pub fn groups(&self) -> &[LepdGroup] {
        &self.groups
    }

    /// The group (index into [`Map::groups`]) of landmark `index`; `None` = always present.
    pub fn group_of(&self, index: LandmarkIndex) -> Option<usize> {
        self.group_of.get(index).copied().flatten()
    }

    /// The landmark evanescence distribution over all landmarks: the product of the groups;
    /// landmarks in no group are always present.
    pub fn lepd(&self) -> Arc<dyn Lepd> {
        Arc::clone(&self.lepd)
    }

    /// Scenario defaults.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The validated spec this map was built from.
    pub fn spec(&self) -> &MapSpec {
        &self.spec
    }

    /// The map as YAML (see [`MapSpec::to_yaml`]); loading it gives an equal map.
    pub fn to_yaml(&self) -> String {
        self.spec.to_yaml()
    }
}

fn validate_landmarks(spec: &MapSpec, file: &Path) -> Result<Vec<Landmark>, ConfigError> {
    spec.landmarks
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let x = coordinate(file, &format!("landmarks[{i}].x_m"), l.x_m)?;
            let y = coordinate(file, &format!("landmarks[{i}].y_m"), l.y_m)?;
            let std = l
                .position_std_m
                .map(|s| {
                    // 0: a surveyed landmark, known exactly.
                    config::check_std_dev(
                        file,
                        &format!("landmarks[{i}].position_std_m"),
                        s,
                        config::ZeroStd::MeansNoiseless,
                    )
                })
                .transpose()?;
            Ok(Landmark {
                id: l.id,
                position: Point2::new(x, y),
                position_std_m: std,
            })
        })
        .collect()
}

fn build_roadmap(spec: &RoadmapSpec, file: &Path) -> Result<Roadmap, ConfigError> {
    let map_err = |e: RoadmapError| -> ConfigError {
        match e {
            RoadmapError::UnknownNode {
                edge,
                node,
                num_nodes,
            } => ConfigError::invalid(
                file,
                format!("roadmap.edges[{edge}]"),
                format!("node index {node} does not exist (there are {num_nodes} nodes)"),
            ),
            RoadmapError::SelfLoop { edge, node } => ConfigError::invalid(
                file,
                format!("roadmap.edges[{edge}]"),
                format!("joins node {node} to itself"),
            ),
            RoadmapError::NonFinite { node } => ConfigError::invalid(
                file,
                format!("roadmap.nodes[{node}]"),
                "coordinates must be finite",
            ),
            RoadmapError::Disconnected { node } => ConfigError::invalid(
                file,
                "roadmap.edges",
                format!("the roadmap is disconnected: node {node} cannot be reached from node 0"),
            ),
            RoadmapError::BadGrid(msg) => ConfigError::invalid(file, "roadmap.grid", msg),
            e @ RoadmapError::TooManyNodes { .. } => {
                ConfigError::invalid(file, "roadmap.nodes", e.to_string())
            }
        }
    };
    match (&spec.nodes, &spec.edges, &spec.grid) {
        (None, None, Some(g)) => {
            let ox = coordinate(file, "roadmap.grid.origin.x_m", g.origin.x_m)?;
            let oy = coordinate(file, "roadmap.grid.origin.y_m", g.origin.y_m)?;
            config::check_range_above(
                file,
                "roadmap.grid.spacing_m",
                g.spacing_m,
                config::DISTANCE_RANGE_M,
            )?;
            for (field, n) in [("roadmap.grid.nx", g.nx), ("roadmap.grid.ny", g.ny)] {
                config::check_count(file, field, n, 1..=MAX_ROADMAP_NODES)?;
            }
            // The far corner must be a coordinate too.
            for (field, o, n) in [("roadmap.grid.nx", ox, g.nx), ("roadmap.grid.ny", oy, g.ny)] {
                coordinate(file, field, o + g.spacing_m * (n - 1) as f64).map_err(|_| {
                    ConfigError::invalid(
                        file,
                        field,
                        format!(
                            "the grid reaches beyond the map frame's range {:?} m",
                            config::COORDINATE_RANGE_M
                        ),
                    )
                })?;
            }
            Roadmap::grid(Point2::new(ox, oy), g.spacing_m, g.nx, g.ny, g.diagonals)
                .map_err(map_err)
        }
        (Some(nodes), edges, None) => {
            if nodes.is_empty() {
                return Err(ConfigError::invalid(
                    file,
                    "roadmap.nodes",
                    "needs at least one node",
                ));
            }
            let edges = edges.as_deref().unwrap_or(&[]);
            for (i, p) in nodes.iter().enumerate() {
                coordinate(file, &format!("roadmap.nodes[{i}].x_m"), p.x_m)?;
                coordinate(file, &format!("roadmap.nodes[{i}].y_m"), p.y_m)?;
            }
            let points = nodes.iter().map(|p| Point2::new(p.x_m, p.y_m)).collect();
            Roadmap::new(points, edges).map_err(map_err)
        }
        (None, Some(_), None) => Err(ConfigError::invalid(
            file,
            "roadmap.edges",
            "edges need `nodes`",
        )),
        (None, None, None) => Err(ConfigError::invalid(
            file,
            "roadmap",
            "give either `nodes` + `edges` or `grid`",
        )),
        (_, _, Some(_)) => Err(ConfigError::invalid(
            file,
            "roadmap.grid",
            "give either `nodes` + `edges` or `grid`, not both",
        )),
    }
}

type Groups = (Vec<LepdGroup>, Vec<Option<usize>>);

fn validate_groups(
    spec: &LepdSpec,
    index_of_id: &BTreeMap<u32, LandmarkIndex>,
    num_landmarks: usize,
    file: &Path,
) -> Result<Groups, ConfigError> {
    let mut group_of: Vec<Option<usize>> = vec![None; num_landmarks];
    let mut groups = Vec::with_capacity(spec.groups.len());
    for (gi, g) in spec.groups.iter().enumerate() {
        let at = |field: &str| format!("lepd.groups[{gi}].{field}");
        if g.members.is_empty() {
            return Err(ConfigError::invalid(
                file,
                at("members"),
                "a group needs at least one member",
            ));
        }
        let mut members = Vec::with_capacity(g.members.len());
        for (mi, &id) in g.members.iter().enumerate() {
            let field = at(&format!("members[{mi}]"));
            let index = *index_of_id.get(&id).ok_or_else(|| {
                ConfigError::invalid(file, &field, format!("unknown landmark id {id}"))
            })?;
            let slot = group_of.get_mut(index).ok_or_else(|| {
                ConfigError::invalid(file, &field, format!("unknown landmark id {id}"))
            })?;
            if let Some(other) = *slot {
                let msg = if other == gi {
                    format!("landmark id {id} is listed twice in this group")
                } else {
                    format!("landmark id {id} is already in lepd.groups[{other}]")
                };
                return Err(ConfigError::invalid(file, field, msg));
            }
            *slot = Some(gi);
            members.push(index);
        }
        // Keys that belong to other kinds are mistakes, not silently ignored.
        let allowed: &[&str] = match g.kind {
            GroupKindSpec::Independent => &["p_present", "p_present_each"],
            GroupKindSpec::Latent => &["p_no_landmarks", "p_present_given_any"],
            GroupKindSpec::Mutex => &[],
            GroupKindSpec::Table => &["rows"],
        };
        for (key, given) in [
            ("p_present", g.p_present.is_some()),
            ("p_present_each", g.p_present_each.is_some()),
            ("p_no_landmarks", g.p_no_landmarks.is_some()),
            ("p_present_given_any", g.p_present_given_any.is_some()),
            ("rows", g.rows.is_some()),
        ] {
            if given && !allowed.contains(&key) {
                return Err(ConfigError::invalid(
                    file,
                    at(key),
                    format!("not a parameter of a {} group", g.kind.as_str()),
                ));
            }
        }
        let required = |key: &str, v: Option<f64>| -> Result<f64, ConfigError> {
            let v = v.ok_or_else(|| {
                ConfigError::invalid(
                    file,
                    at(key),
                    format!("required for a {} group", g.kind.as_str()),
                )
            })?;
            config::require_probability(file, &at(key), v)
        };
        let kind = match g.kind {
            GroupKindSpec::Independent => match (g.p_present, &g.p_present_each) {
                (Some(p), None) => {
                    let p = config::require_probability(file, &at("p_present"), p)?;
                    GroupKind::Independent {
                        p_present: vec![p; members.len()],
                    }
                }
                (None, Some(ps)) => {
                    if ps.len() != members.len() {
                        return Err(ConfigError::invalid(
                            file,
                            at("p_present_each"),
                            format!(
                                "has {} values but the group has {} members",
                                ps.len(),
                                members.len()
                            ),
                        ));
                    }
                    let p_present = ps
                        .iter()
                        .enumerate()
                        .map(|(i, &p)| {
                            config::require_probability(
                                file,
                                &at(&format!("p_present_each[{i}]")),
                                p,
                            )
                        })
                        .collect::<Result<_, _>>()?;
                    GroupKind::Independent { p_present }
                }
                _ => {
                    return Err(ConfigError::invalid(
                        file,
                        at("p_present"),
                        "give exactly one of `p_present` (one for all) or `p_present_each`",
                    ));
                }
            },
            GroupKindSpec::Latent => GroupKind::Latent {
                p_no_landmarks: required("p_no_landmarks", g.p_no_landmarks)?,
                p_present_given_any: required("p_present_given_any", g.p_present_given_any)?,
            },
            GroupKindSpec::Mutex => GroupKind::Mutex,
            GroupKindSpec::Table => {
                let rows = validate_table(g, gi, index_of_id, &members, file)?;
                GroupKind::Table { rows }
            }
        };
        groups.push(LepdGroup { kind, members });
    }
    Ok((groups, group_of))
}

fn validate_table(
    g: &GroupSpec,
    gi: usize,
    index_of_id: &BTreeMap<u32, LandmarkIndex>,
    members: &[LandmarkIndex],
    file: &Path,
) -> Result<Vec<(LandmarkSet, f64)>, ConfigError> {
    let rows_spec = g.rows.as_ref().ok_or_else(|| {
        ConfigError::invalid(
            file,
            format!("lepd.groups[{gi}].rows"),
            "required for a table group",
        )
    })?;
    if rows_spec.is_empty() {
        return Err(ConfigError::invalid(
            file,
            format!("lepd.groups[{gi}].rows"),
            "a table needs at least one row",
        ));
    }
    let member_set: LandmarkSet = members.iter().copied().collect();
    let mut rows: Vec<(LandmarkSet, f64)> = Vec::with_capacity(rows_spec.len());
    let mut total = 0.0;
    for (ri, r) in rows_spec.iter().enumerate() {
        let at = |field: &str| format!("lepd.groups[{gi}].rows[{ri}].{field}");
        let mut present = LandmarkSet::new();
        for (pi, &id) in r.present.iter().enumerate() {
            let field = at(&format!("present[{pi}]"));
            let index = index_of_id
                .get(&id)
                .copied()
                .filter(|i| member_set.contains(*i))
                .ok_or_else(|| {
                    ConfigError::invalid(
                        file,
                        &field,
                        format!("landmark id {id} is not a member of this group"),
                    )
                })?;
            if !present.insert(index) {
                return Err(ConfigError::invalid(
                    file,
                    field,
                    format!("landmark id {id} is listed twice"),
                ));
            }
        }
        let p = config::require_probability(file, &at("probability"), r.probability)?;
        if let Some(first) = rows.iter().position(|(s, _)| *s == present) {
            return Err(ConfigError::invalid(
                file,
                at("present"),
                format!("the same pattern as rows[{first}]"),
            ));
        }
        total += p;
        rows.push((present, p));
    }
    if (total - 1.0).abs() > TABLE_SUM_TOLERANCE {
        return Err(ConfigError::invalid(
            file,
            format!("lepd.groups[{gi}].rows"),
            format!("probabilities sum to {total}, not 1"),
        ));
    }
    Ok(rows)
}

/// A map-frame coordinate, m, in [`config::COORDINATE_RANGE_M`].
fn coordinate(file: &Path, field: &str, v: f64) -> Result<f64, ConfigError> {
    config::check_range(file, field, v, config::COORDINATE_RANGE_M)
}

/// Most a scenario's sensor range may be, m.
pub const MAX_SENSOR_RANGE_M: f64 = 1e3;

fn validate_scenario(spec: &ScenarioSpec, file: &Path) -> Result<Scenario, ConfigError> {
    let point = |field: &str, p: &Option<PointSpec>| -> Result<Option<Point2<f64>>, ConfigError> {
        p.as_ref()
            .map(|p| {
                Ok(Point2::new(
                    coordinate(file, &format!("{field}.x_m"), p.x_m)?,
                    coordinate(file, &format!("{field}.y_m"), p.y_m)?,
                ))
            })
            .transpose()
    };
    let positive = |field: &str, v: Option<f64>, max: f64| -> Result<Option<f64>, ConfigError> {
        v.map(|v| config::check_range_above(file, field, v, 0.0..=max))
            .transpose()
    };
    Ok(Scenario {
        start: point("scenario.start", &spec.start)?,
        start_heading_rad: spec
            .start_heading_rad
            .map(|h| {
                config::check_range(
                    file,
                    "scenario.start_heading_rad",
                    h,
                    config::ANGLE_RANGE_RAD,
                )
            })
            .transpose()?
            .unwrap_or(0.0),
        goal: point("scenario.goal", &spec.goal)?,
        max_sensor_range_m: positive(
            "scenario.max_sensor_range_m",
            spec.max_sensor_range_m,
            MAX_SENSOR_RANGE_M,
        )?,
        connection_radius_m: positive(
            "scenario.connection_radius_m",
            spec.connection_radius_m,
            *config::DISTANCE_RANGE_M.end(),
        )?,
    })
}

/// Builds the product LEPD of the groups (landmarks in no group are always present).
fn build_lepd(groups: &[LepdGroup]) -> Result<Arc<dyn Lepd>, crate::lepd::LepdError> {
    use crate::lepd::{Independent, Latent, Mutex, Product, Table};
    let mut parts: Vec<Arc<dyn Lepd>> = Vec::with_capacity(groups.len());
    for g in groups {
        let part: Arc<dyn Lepd> = match &g.kind {
            GroupKind::Independent { p_present } => Arc::new(Independent::new(
                g.members
                    .iter()
                    .copied()
                    .zip(p_present.iter().copied())
                    .collect(),
            )?),
            GroupKind::Latent {
                p_no_landmarks,
                p_present_given_any,
            } => Arc::new(Latent::new(
                g.member_set(),
                *p_no_landmarks,
                *p_present_given_any,
            )?),
            GroupKind::Mutex => Arc::new(Mutex::new(g.member_set())?),
            GroupKind::Table { rows } => Arc::new(Table::new(g.member_set(), rows.clone())?),
        };
        parts.push(part);
    }
    Ok(Arc::new(Product::new(parts)?))
}

#[cfg(test)]
mod tests;
