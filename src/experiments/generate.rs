//! The paper's 66 simulation environments (docs/REFERENCE.md, Evaluation), generated from one
//! seed and written as map files plus a manifest.
//!
//! In: a [`GeneratorOptions`] (seed and the choices where the reference generator and the
//! paper disagree). Out: a list of [`Environment`]s, each a [`MapSpec`] with its family,
//! parameters and the seeds of its trials; [`write`] puts them in a directory as
//! `manifest.yaml` + `env/<name>.yaml`, byte-identically for the same options.
//!
//! Every environment: 100 m x 100 m, the 11 x 11 grid roadmap with 10 m spacing, 8-connected,
//! sensor range 5 m, start/goal connection radius 20 m.

use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::{self, ConfigError};
use crate::map::{
    GridSpec, GroupKindSpec, GroupSpec, LandmarkSpec, LepdSpec, Map, MapSpec, PointSpec,
    RoadmapSpec, ScenarioSpec,
};

/// Side of the square region, metres.
pub const REGION_M: f64 = 100.0;
/// Roadmap grid spacing, metres.
pub const GRID_SPACING_M: f64 = 10.0;
/// Roadmap nodes per side.
pub const GRID_NODES_PER_SIDE: usize = 11;
/// Sensor range used in every environment, metres (reference `max_sensor_range_m`).
pub const MAX_SENSOR_RANGE_M: f64 = 5.0;
/// Start/goal connection radius, metres (reference `start_goal_connection_radius_m`).
pub const CONNECTION_RADIUS_M: f64 = crate::planning::DEFAULT_CONNECTION_RADIUS_M;
/// Presence probabilities p_l of the latent and independent families.
pub const P_LANDMARK: [f64; 5] = [0.1, 0.25, 0.5, 0.75, 1.0 - 1e-6];
/// Landmark densities (landmarks per m²) of the diffuse families.
pub const DENSITIES_PER_M2: [f64; 2] = [1e-3, 1e-2];
/// Numbers of classes of the semantic and mutex families.
pub const NUM_CLASSES: [usize; 3] = [2, 4, 8];
/// Cluster-centre densities (centres per m²) of the spatial family.
pub const CLUSTER_DENSITIES_PER_M2: [f64; 2] = [5e-4, 1e-3];
/// Probabilities that a whole latent group is gone, spatial family (and semantic with
/// [`SemanticVariant::BothPNo`]).
pub const P_NO_LANDMARKS: [f64; 2] = [0.1, 0.5];
/// The one p_no_landmarks the reference's semantic environments end up with (notebook bug).
pub const SEMANTIC_P_NO_LANDMARKS: f64 = 0.5;
/// Landmarks per spatial cluster (int(0.1 * 100) in the reference).
pub const LANDMARKS_PER_CLUSTER: usize = 10;
/// Side of a cluster's box, metres.
pub const CLUSTER_BOX_M: f64 = 10.0;

/// The four environment families of the paper's table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// Diffuse landmarks, each present independently with p_l.
    Independent,
    /// Diffuse landmarks in classes; exactly one of each class present.
    Mutex,
    /// Diffuse landmarks in classes; each class a latent group.
    Semantic,
    /// Clustered landmarks; each cluster a latent group.
    Spatial,
}

impl Family {
    /// The name used in files and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Family::Independent => "independent",
            Family::Mutex => "mutex",
            Family::Semantic => "semantic",
            Family::Spatial => "spatial",
        }
    }

    /// All families in the paper table's order.
    pub const ALL: [Family; 4] = [
        Family::Independent,
        Family::Mutex,
        Family::Semantic,
        Family::Spatial,
    ];
}

/// Which semantic environments to generate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SemanticVariant {
    /// The paper's table (30 environments): p_no_landmarks = 0.5 only, which is what the
    /// reference notebook actually produced.
    Paper,
    /// What the notebook meant to produce (60): p_no_landmarks in {0.1, 0.5}.
    BothPNo,
}

/// Where a spatial cluster's 10 m box lies relative to its sampled centre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ClusterBox {
    /// Centred on the centre, as the paper says ("a 10 m x 10 m region around the centre").
    Centered,
    /// The centre is the box's lower-left corner, as the reference code does (landmarks up
    /// to 110 m).
    Corner,
}

/// Generator options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeneratorOptions {
    /// Master seed: everything (positions, trial seeds) derives from it.
    pub seed: u64,
    /// Semantic family variant.
    pub semantic: SemanticVariant,
    /// Spatial cluster box placement.
    pub cluster_box: ClusterBox,
}

impl GeneratorOptions {
    /// The paper's choices with `seed`.
    pub fn paper(seed: u64) -> Self {
        Self {
            seed,
            semantic: SemanticVariant::Paper,
            cluster_box: ClusterBox::Centered,
        }
    }
}

/// The parameters an environment was drawn with (each `None` where the family has none).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvParams {
    /// Presence probability of a landmark (given its group is not wiped out).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p_landmark: Option<f64>,
    /// Probability that a whole latent group is gone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p_no_landmarks: Option<f64>,
    /// Landmark density, per m² (diffuse families).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density_per_m2: Option<f64>,
    /// Number of classes (semantic, mutex).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub num_classes: Option<usize>,
    /// Cluster-centre density, per m² (spatial).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cluster_density_per_m2: Option<f64>,
}

/// One generated environment.
#[derive(Debug, Clone, PartialEq)]
pub struct Environment {
    /// Unique name, `NN-family-params`; also the map file's stem.
    pub name: String,
    /// Its family.
    pub family: Family,
    /// The parameters it was drawn with.
    pub params: EnvParams,
    /// The map.
    pub map: MapSpec,
    /// Seed of the start/goal draws of its trials.
    pub start_goal_seed: u64,
    /// Seed of the evanescence configurations its plans are evaluated on.
    pub evaluation_seed: u64,
}

/// Number of points of a density over an area: the reference's `int(density * w * h)`,
/// guarded against `0.1 * 100 = 10.000000000000002`-style rounding.
fn count(density_per_m2: f64, area_m2: f64) -> usize {
    let x = density_per_m2 * area_m2;
    let r = x.round();
    let n = if (x - r).abs() < 1e-9 { r } else { x.floor() };
    // Densities are small positive constants: the value is a small non-negative integer.
    n.max(0.0) as usize
}

/// Rounds to a millimetre so files stay readable.
fn mm(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

fn uniform_point(rng: &mut ChaCha8Rng, x0: f64, y0: f64, side: f64) -> (f64, f64) {
    let x = x0 + side * rng.random::<f64>();
    let y = y0 + side * rng.random::<f64>();
    (mm(x), mm(y))
}

/// Builds a map from landmark clusters: each inner list becomes consecutive ids and one group.
fn map_spec(
    name: &str,
    description: String,
    points: &[Vec<(f64, f64)>],
    group: impl Fn(Vec<u32>) -> Option<GroupSpec>,
) -> MapSpec {
    let mut landmarks = Vec::new();
    let mut groups = Vec::new();
    for cluster in points {
        let mut ids = Vec::with_capacity(cluster.len());
        for &(x, y) in cluster {
            let id = landmarks.len() as u32;
            landmarks.push(LandmarkSpec {
                id,
                x_m: x,
                y_m: y,
                position_std_m: None,
            });
            ids.push(id);
        }
        if !ids.is_empty() {
            groups.extend(group(ids));
        }
    }
    MapSpec {
        name: name.to_string(),
        description,
        landmarks,
        roadmap: RoadmapSpec {
            nodes: None,
            edges: None,
            grid: Some(GridSpec {
                origin: PointSpec { x_m: 0.0, y_m: 0.0 },
                spacing_m: GRID_SPACING_M,
                nx: GRID_NODES_PER_SIDE,
                ny: GRID_NODES_PER_SIDE,
                diagonals: true,
            }),
        },
        lepd: LepdSpec { groups },
        scenario: ScenarioSpec {
            start: None,
            start_heading_rad: None,
            goal: None,
            max_sensor_range_m: Some(MAX_SENSOR_RANGE_M),
            connection_radius_m: Some(CONNECTION_RADIUS_M),
        },
    }
}

fn latent(p_no: f64, p_l: f64) -> impl Fn(Vec<u32>) -> Option<GroupSpec> {
    move |members| {
        Some(GroupSpec {
            kind: GroupKindSpec::Latent,
            members,
            p_present: None,
            p_present_each: None,
            p_no_landmarks: Some(p_no),
            p_present_given_any: Some(p_l),
            rows: None,
        })
    }
}

struct Draft {
    family: Family,
    params: EnvParams,
    label: String,
}

fn drafts(opts: &GeneratorOptions) -> Vec<Draft> {
    let mut out = Vec::new();
    for &density in &DENSITIES_PER_M2 {
        for &p_l in &P_LANDMARK {
            out.push(Draft {
                family: Family::Independent,
                params: EnvParams {
                    p_landmark: Some(p_l),
                    density_per_m2: Some(density),
                    ..Default::default()
                },
                label: format!("pl{p_l}-density{density}"),
            });
        }
    }
    for &density in &DENSITIES_PER_M2 {
        for &classes in &NUM_CLASSES {
            out.push(Draft {
                family: Family::Mutex,
                params: EnvParams {
                    density_per_m2: Some(density),
                    num_classes: Some(classes),
                    ..Default::default()
                },
                label: format!("classes{classes}-density{density}"),
            });
        }
    }
    let semantic_p_no: &[f64] = match opts.semantic {
        SemanticVariant::Paper => &[SEMANTIC_P_NO_LANDMARKS],
        SemanticVariant::BothPNo => &P_NO_LANDMARKS,
    };
    for &density in &DENSITIES_PER_M2 {
        for &classes in &NUM_CLASSES {
            for &p_no in semantic_p_no {
                for &p_l in &P_LANDMARK {
                    out.push(Draft {
                        family: Family::Semantic,
                        params: EnvParams {
                            p_landmark: Some(p_l),
                            p_no_landmarks: Some(p_no),
                            density_per_m2: Some(density),
                            num_classes: Some(classes),
                            ..Default::default()
                        },
                        label: format!("pl{p_l}-pno{p_no}-classes{classes}-density{density}"),
                    });
                }
            }
        }
    }
    for &cluster_density in &CLUSTER_DENSITIES_PER_M2 {
        for &p_no in &P_NO_LANDMARKS {
            for &p_l in &P_LANDMARK {
                out.push(Draft {
                    family: Family::Spatial,
                    params: EnvParams {
                        p_landmark: Some(p_l),
                        p_no_landmarks: Some(p_no),
                        cluster_density_per_m2: Some(cluster_density),
                        ..Default::default()
                    },
                    label: format!("pl{p_l}-pno{p_no}-clusters{cluster_density}"),
                });
            }
        }
    }
    out
}

/// Generates every environment for `opts`, in the paper table's family order.
pub fn generate(opts: &GeneratorOptions) -> Vec<Environment> {
    let mut master = ChaCha8Rng::seed_from_u64(opts.seed);
    let area = REGION_M * REGION_M;
    drafts(opts)
        .into_iter()
        .enumerate()
        .map(|(i, d)| {
            let env_seed: u64 = master.random();
            let start_goal_seed = master.random_range(0..1_000_000_000u64);
            let evaluation_seed = master.random_range(0..1_000_000_000u64);
            let mut rng = ChaCha8Rng::seed_from_u64(env_seed);
            let name = format!("{i:02}-{}-{}", d.family.as_str(), d.label);
            let p = &d.params;
            let p_l = p.p_landmark.unwrap_or(1.0);
            let diffuse = |rng: &mut ChaCha8Rng, n: usize| -> Vec<(f64, f64)> {
                (0..n)
                    .map(|_| uniform_point(rng, 0.0, 0.0, REGION_M))
                    .collect()
            };
            let classes = |rng: &mut ChaCha8Rng| -> Vec<Vec<(f64, f64)>> {
                let k = p.num_classes.unwrap_or(1);
                let per_class = count(p.density_per_m2.unwrap_or(0.0) / k as f64, area);
                (0..k).map(|_| diffuse(rng, per_class)).collect()
            };
            let map = match d.family {
                Family::Independent => {
                    let n = count(p.density_per_m2.unwrap_or(0.0), area);
                    let points = vec![diffuse(&mut rng, n)];
                    map_spec(
                        &name,
                        format!("Independent family: {n} diffuse landmarks, each present with p = {p_l}."),
                        &points,
                        |members| {
                            Some(GroupSpec {
                                kind: GroupKindSpec::Independent,
                                members,
                                p_present: Some(p_l),
                                p_present_each: None,
                                p_no_landmarks: None,
                                p_present_given_any: None,
                                rows: None,
                            })
                        },
                    )
                }
                Family::Mutex => {
                    let points = classes(&mut rng);
                    map_spec(
                        &name,
                        format!(
                            "Mutex family: {} classes of {} diffuse landmarks, exactly one of each class present.",
                            points.len(),
                            points.first().map_or(0, Vec::len)
                        ),
                        &points,
                        |members| {
                            Some(GroupSpec {
                                kind: GroupKindSpec::Mutex,
                                members,
                                p_present: None,
                                p_present_each: None,
                                p_no_landmarks: None,
                                p_present_given_any: None,
                                rows: None,
                            })
                        },
                    )
                }
                Family::Semantic => {
                    let points = classes(&mut rng);
                    let p_no = p.p_no_landmarks.unwrap_or(0.0);
                    map_spec(
                        &name,
                        format!(
                            "Semantic family: {} classes of {} diffuse landmarks, each class latent (p_no_landmarks = {p_no}, p_present_given_any = {p_l}).",
                            points.len(),
                            points.first().map_or(0, Vec::len)
                        ),
                        &points,
                        latent(p_no, p_l),
                    )
                }
                Family::Spatial => {
                    let clusters = count(p.cluster_density_per_m2.unwrap_or(0.0), area);
                    let p_no = p.p_no_landmarks.unwrap_or(0.0);
                    let points: Vec<Vec<(f64, f64)>> = (0..clusters)
                        .map(|_| {
                            let cx = REGION_M * rng.random::<f64>();
                            let cy = REGION_M * rng.random::<f64>();
                            let (x0, y0) = match opts.cluster_box {
                                ClusterBox::Centered => {
                                    (cx - CLUSTER_BOX_M / 2.0, cy - CLUSTER_BOX_M / 2.0)
                                }
                                ClusterBox::Corner => (cx, cy),
                            };
                            (0..LANDMARKS_PER_CLUSTER)
                                .map(|_| uniform_point(&mut rng, x0, y0, CLUSTER_BOX_M))
                                .collect()
                        })
                        .collect();
                    map_spec(
                        &name,
                        format!(
                            "Spatial family: {clusters} clusters of {LANDMARKS_PER_CLUSTER} landmarks, each cluster latent (p_no_landmarks = {p_no}, p_present_given_any = {p_l})."
                        ),
                        &points,
                        latent(p_no, p_l),
                    )
                }
            };
            Environment {
                name,
                family: d.family,
                params: d.params,
                map,
                start_goal_seed,
                evaluation_seed,
            }
        })
        .collect()
}

/// The manifest file name inside an environment directory.
pub const MANIFEST_FILE: &str = "manifest.yaml";

/// One manifest entry, as read back by the runner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestEntry {
    /// Environment name.
    pub name: String,
    /// Family.
    pub family: Family,
    /// Map file, relative to the manifest's directory.
    pub map: PathBuf,
    /// Number of landmarks.
    pub num_landmarks: usize,
    /// Seed of the start/goal draws.
    pub start_goal_seed: u64,
    /// Seed of the evaluation configurations.
    pub evaluation_seed: u64,
    /// Generation parameters.
    pub params: EnvParams,
}

/// The manifest: how the environments were generated and where their maps are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Master seed.
    pub generator_seed: u64,
    /// Semantic variant.
    pub semantic: SemanticVariant,
    /// Cluster box placement.
    pub cluster_box: ClusterBox,
    /// The environments, in order.
    pub environments: Vec<ManifestEntry>,
}

impl Manifest {
    /// Loads `DIR/manifest.yaml`.
    pub fn load(dir: &Path) -> Result<Self, ConfigError> {
        config::load_yaml(&dir.join(MANIFEST_FILE))
    }
}

/// The manifest text for `envs` (deterministic), written by serde.
pub fn manifest_yaml(opts: &GeneratorOptions, envs: &[Environment]) -> String {
    let manifest = Manifest {
        generator_seed: opts.seed,
        semantic: opts.semantic,
        cluster_box: opts.cluster_box,
        environments: envs
            .iter()
            .map(|e| ManifestEntry {
                name: e.name.clone(),
                family: e.family,
                map: PathBuf::from(format!("env/{}.yaml", e.name)),
                num_landmarks: e.map.landmarks.len(),
                start_goal_seed: e.start_goal_seed,
                evaluation_seed: e.evaluation_seed,
                params: e.params.clone(),
            })
            .collect(),
    };
    // Serialising plain structs and enums cannot fail; an empty body would fail to load.
    let body = serde_saphyr::to_string(&manifest).unwrap_or_default();
    format!(
        "# brule experiment environments (written by `brule experiment generate`; do not edit)\n{body}"
    )
}

/// Errors writing the environments.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// A file could not be written.
    #[error("{}: cannot write: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A generated map failed validation (a bug in the generator).
    #[error("generated map is invalid: {0}")]
    Invalid(#[from] ConfigError),
}

/// Validates every environment and writes `dir/manifest.yaml` and `dir/env/<name>.yaml`.
pub fn write(
    dir: &Path,
    opts: &GeneratorOptions,
    envs: &[Environment],
) -> Result<(), GenerateError> {
    let env_dir = dir.join("env");
    std::fs::create_dir_all(&env_dir).map_err(|source| GenerateError::Io {
        path: env_dir.clone(),
        source,
    })?;
    for e in envs {
        let path = env_dir.join(format!("{}.yaml", e.name));
        Map::from_spec(e.map.clone(), &path)?;
        std::fs::write(&path, e.map.to_yaml())
            .map_err(|source| GenerateError::Io { path, source })?;
    }
    let path = dir.join(MANIFEST_FILE);
    std::fs::write(&path, manifest_yaml(opts, envs))
        .map_err(|source| GenerateError::Io { path, source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn family_counts(envs: &[Environment]) -> BTreeMap<Family, usize> {
        let mut m = BTreeMap::new();
        for e in envs {
            *m.entry(e.family).or_insert(0) += 1;
        }
        m
    }

    #[test]
    fn family_counts_match_the_paper_table() {
        let envs = generate(&GeneratorOptions::paper(7));
        assert_eq!(envs.len(), 66);
        let counts = family_counts(&envs);
        assert_eq!(counts[&Family::Independent], 10);
        assert_eq!(counts[&Family::Mutex], 6);
        assert_eq!(counts[&Family::Semantic], 30);
        assert_eq!(counts[&Family::Spatial], 20);
        let both = generate(&GeneratorOptions {
            semantic: SemanticVariant::BothPNo,
            ..GeneratorOptions::paper(7)
        });
        assert_eq!(family_counts(&both)[&Family::Semantic], 60);
        let names: std::collections::HashSet<_> = envs.iter().map(|e| &e.name).collect();
        assert_eq!(names.len(), 66);
    }

    #[test]
    fn landmark_counts_follow_the_reference_densities() {
        let envs = generate(&GeneratorOptions::paper(1));
        for e in &envs {
            let n = e.map.landmarks.len();
            let p = &e.params;
            let expected = match (e.family, p.density_per_m2, p.num_classes) {
                (Family::Independent, Some(d), _) => {
                    if d < 5e-3 {
                        10
                    } else {
                        100
                    }
                }
                (Family::Mutex | Family::Semantic, Some(d), Some(k)) => {
                    let per = match (d < 5e-3, k) {
                        (true, 2) => 5,
                        (true, 4) => 2,
                        (true, _) => 1,
                        (false, 2) => 50,
                        (false, 4) => 25,
                        (false, _) => 12,
                    };
                    assert_eq!(e.map.lepd.groups.len(), k, "{}", e.name);
                    per * k
                }
                (Family::Spatial, _, _) => {
                    let clusters = if p.cluster_density_per_m2 == Some(5e-4) {
                        5
                    } else {
                        10
                    };
                    assert_eq!(e.map.lepd.groups.len(), clusters, "{}", e.name);
                    10 * clusters
                }
                other => panic!("unexpected {other:?}"),
            };
            assert_eq!(n, expected, "{}", e.name);
            for l in &e.map.landmarks {
                assert!(
                    (0.0..=REGION_M).contains(&l.x_m) && (0.0..=REGION_M).contains(&l.y_m)
                        || e.family == Family::Spatial
                );
            }
        }
    }

    #[test]
    fn clusters_lie_in_their_box() {
        for (cluster_box, lo, hi) in [
            (ClusterBox::Centered, -5.0, 105.0),
            (ClusterBox::Corner, 0.0, 110.0),
        ] {
            let envs = generate(&GeneratorOptions {
                cluster_box,
                ..GeneratorOptions::paper(3)
            });
            for e in envs.iter().filter(|e| e.family == Family::Spatial) {
                for g in &e.map.lepd.groups {
                    let pts: Vec<_> = g
                        .members
                        .iter()
                        .map(|&id| &e.map.landmarks[id as usize])
                        .collect();
                    let (min_x, max_x) = pts.iter().fold((f64::MAX, f64::MIN), |(a, b), l| {
                        (a.min(l.x_m), b.max(l.x_m))
                    });
                    let (min_y, max_y) = pts.iter().fold((f64::MAX, f64::MIN), |(a, b), l| {
                        (a.min(l.y_m), b.max(l.y_m))
                    });
                    assert!(max_x - min_x <= CLUSTER_BOX_M && max_y - min_y <= CLUSTER_BOX_M);
                    assert!(min_x >= lo && max_x <= hi && min_y >= lo && max_y <= hi);
                }
            }
        }
    }

    #[test]
    fn same_seed_gives_byte_identical_files_and_other_seeds_differ() {
        let opts = GeneratorOptions::paper(42);
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        write(a.path(), &opts, &generate(&opts)).unwrap();
        write(b.path(), &opts, &generate(&opts)).unwrap();
        let manifest = Manifest::load(a.path()).unwrap();
        assert_eq!(manifest.environments.len(), 66);
        let mut files = vec![PathBuf::from(MANIFEST_FILE)];
        files.extend(manifest.environments.iter().map(|e| e.map.clone()));
        for f in &files {
            let x = std::fs::read(a.path().join(f)).unwrap();
            let y = std::fs::read(b.path().join(f)).unwrap();
            assert_eq!(x, y, "{}", f.display());
        }
        // Every written map loads and equals what was generated.
        let envs = generate(&opts);
        for (entry, env) in manifest.environments.iter().zip(&envs) {
            let m = Map::load(&a.path().join(&entry.map)).unwrap();
            assert_eq!(m.spec(), &env.map);
            assert_eq!(entry.num_landmarks, m.landmarks().len());
            assert_eq!(entry.params, env.params);
            assert_eq!(entry.start_goal_seed, env.start_goal_seed);
        }
        let other = generate(&GeneratorOptions::paper(43));
        assert_ne!(other[0].map, envs[0].map);
    }
}
