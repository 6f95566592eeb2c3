//! One model of the robot: how its odometry drifts and how noisy its range/bearing
//! measurements are, as the estimator and the planner both believe it (the launch config's
//! `model:` section).
//!
//! Why one place: a filter whose process noise is smaller than the robot's real drift is
//! overconfident (its NEES against the truth climbs), and a planner that predicts with other
//! numbers plans for a robot that is not the one driving. So the EKF's noise
//! ([`crate::estimation::EkfConfig`]), the planner's motion and sensing models
//! ([`crate::belief::PlanningModels`]) and, unless a launch says otherwise, the simulator's
//! truth (`sim.physics.odometry`, `sim.physics.oracle`) are all derived from one
//! [`RobotModel`]. The sensor range (`detection.max_range_m`) and the cameras' fields of view
//! and mounts (`cameras[i].mount`, `hfov_rad`) are already in the launch config and are read
//! from there, not repeated here.
//!
//! The process noise over an odometry increment of arc length `s` (m) and duration `dt` (s),
//! added in the robot body frame at its end (REP-103: x forward, y left, theta CCW), is
//! `diag(a^2 s + p^2 dt, c^2 s + p^2 dt, h^2 s + hs^2 dt)` (docs/REFERENCE.md, Models).

use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::{
    ConfigError, NOISE_RANGE, ZeroStd, check_range, check_range_above, check_std_dev,
};

/// A named set of model values (`model.preset`); every key written in the launch's `model:`
/// section overrides the preset's value for that key.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelPreset {
    /// The built-in simulated robot's own noise (the default of `sim.physics`), so that a
    /// simulated trial at drift x1 is matched: along/cross-track 0.02 m/sqrt(m), no time
    /// position noise, heading 1e-3 rad/sqrt(m) and 1e-3 rad/sqrt(s), range 0.05 m, bearing
    /// 0.01 rad, static landmarks, every visible tag detected.
    #[default]
    Simulated,
    /// The authors' Spot estimator (brule-reference.md section 10, `estimation_node.py`):
    /// along/cross-track 0.02, time position 1e-4 m/sqrt(s), heading 1e-4 rad/sqrt(m) and
    /// 1e-5 rad/sqrt(s), landmark random walk 1e-3 m/sqrt(s), range 0.1 m, bearing 0.02 rad.
    /// For reproducing the paper's robot runs: against the built-in simulator its heading
    /// noise is 10-100x too small, and the filter is overconfident.
    SpotReference,
    /// The authors' simulation models (brule-reference.md section 1, `run_experiment.cc`):
    /// along-track 0.05, cross-track 1e-9 m/sqrt(m), time position 1e-3 m/sqrt(s), heading
    /// 1e-3 rad/sqrt(m) and 1e-10 rad/sqrt(s), landmark 1e-3 m/sqrt(s), range 0.1 m, bearing
    /// 0.01 rad: the paper's simulation experiments.
    PaperSimulation,
}

impl ModelPreset {
    /// The preset's name as written in a launch config.
    pub fn name(self) -> &'static str {
        match self {
            Self::Simulated => "simulated",
            Self::SpotReference => "spot_reference",
            Self::PaperSimulation => "paper_simulation",
        }
    }

    /// The preset's values.
    pub fn model(self) -> RobotModel {
        match self {
            Self::Simulated => RobotModel {
                odometry: OdometryModel {
                    along_track_noise_m_per_sqrt_m: 0.02,
                    cross_track_noise_m_per_sqrt_m: 0.02,
                    position_noise_m_per_sqrt_s: 0.0,
                    heading_noise_rad_per_sqrt_m: 1e-3,
                    heading_noise_rad_per_sqrt_s: 1e-3,
                },
                range_bearing: RangeBearingModel {
                    range_noise_std_m: 0.05,
                    bearing_noise_std_rad: 0.01,
                    min_range_m: 0.1,
                },
                landmark_noise_m_per_sqrt_s: 0.0,
                detection_probability: 1.0,
            },
            Self::SpotReference => RobotModel {
                odometry: OdometryModel {
                    along_track_noise_m_per_sqrt_m: 0.02,
                    cross_track_noise_m_per_sqrt_m: 0.02,
                    position_noise_m_per_sqrt_s: 1e-4,
                    heading_noise_rad_per_sqrt_m: 1e-4,
                    heading_noise_rad_per_sqrt_s: 1e-5,
                },
                range_bearing: RangeBearingModel {
                    range_noise_std_m: 0.1,
                    bearing_noise_std_rad: 0.02,
                    min_range_m: 0.1,
                },
                landmark_noise_m_per_sqrt_s: 1e-3,
                detection_probability: 1.0,
            },
            Self::PaperSimulation => RobotModel {
                odometry: OdometryModel {
                    along_track_noise_m_per_sqrt_m: 5e-2,
                    cross_track_noise_m_per_sqrt_m: 1e-9,
                    position_noise_m_per_sqrt_s: 1e-3,
                    heading_noise_rad_per_sqrt_m: 1e-3,
                    heading_noise_rad_per_sqrt_s: 1e-10,
                },
                range_bearing: RangeBearingModel {
                    range_noise_std_m: 0.1,
                    bearing_noise_std_rad: 0.01,
                    min_range_m: 0.1,
                },
                landmark_noise_m_per_sqrt_s: 1e-3,
                detection_probability: 1.0,
            },
        }
    }
}

/// Odometry drift: the process noise of the estimator and the planner.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OdometryModel {
    /// `a`: along-track (body x) position noise, m per sqrt(m driven).
    pub along_track_noise_m_per_sqrt_m: f64,
    /// `c`: cross-track (body y) position noise, m per sqrt(m driven).
    pub cross_track_noise_m_per_sqrt_m: f64,
    /// `p`: position noise per sqrt(second) on both body axes, m per sqrt(s).
    pub position_noise_m_per_sqrt_s: f64,
    /// `h`: heading noise, rad per sqrt(m driven).
    pub heading_noise_rad_per_sqrt_m: f64,
    /// `hs`: heading noise, rad per sqrt(s) (gyro drift; also while turning in place).
    pub heading_noise_rad_per_sqrt_s: f64,
}

/// One range/bearing measurement of a tag from `base_link`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RangeBearingModel {
    /// Standard deviation of the range, m.
    pub range_noise_std_m: f64,
    /// Standard deviation of the bearing, rad.
    pub bearing_noise_std_rad: f64,
    /// Tags closer than this are not used (the linearisation is poor there), m.
    pub min_range_m: f64,
}

/// The robot's motion and sensing, resolved: every value the estimator and the planner need.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotModel {
    /// Odometry drift.
    pub odometry: OdometryModel,
    /// Range/bearing measurement noise.
    pub range_bearing: RangeBearingModel,
    /// Random walk of each mapped landmark's position, m per sqrt(s) per axis (0: the tags do
    /// not move, as in the simulated world).
    pub landmark_noise_m_per_sqrt_s: f64,
    /// Probability that a present tag in a camera's view and range is detected (the planner's
    /// expected information scales with it), in (0, 1].
    pub detection_probability: f64,
}

impl Default for RobotModel {
    fn default() -> Self {
        ModelPreset::default().model()
    }
}

impl fmt::Display for RobotModel {
    /// One line for run summaries and logs: every value with its unit.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = &self.odometry;
        let r = &self.range_bearing;
        write!(
            f,
            "odometry along {} m/sqrt(m), cross {} m/sqrt(m), position {} m/sqrt(s), heading {} \
             rad/sqrt(m) + {} rad/sqrt(s); range {} m, bearing {} rad (min range {} m); landmark \
             walk {} m/sqrt(s); detection probability {}",
            o.along_track_noise_m_per_sqrt_m,
            o.cross_track_noise_m_per_sqrt_m,
            o.position_noise_m_per_sqrt_s,
            o.heading_noise_rad_per_sqrt_m,
            o.heading_noise_rad_per_sqrt_s,
            r.range_noise_std_m,
            r.bearing_noise_std_rad,
            r.min_range_m,
            self.landmark_noise_m_per_sqrt_s,
            self.detection_probability,
        )
    }
}

/// `model.odometry` as written: each key optional (the preset's value when left out).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometrySpec {
    /// See [`OdometryModel::along_track_noise_m_per_sqrt_m`].
    pub along_track_noise_m_per_sqrt_m: Option<f64>,
    /// See [`OdometryModel::cross_track_noise_m_per_sqrt_m`].
    pub cross_track_noise_m_per_sqrt_m: Option<f64>,
    /// See [`OdometryModel::position_noise_m_per_sqrt_s`].
    pub position_noise_m_per_sqrt_s: Option<f64>,
    /// See [`OdometryModel::heading_noise_rad_per_sqrt_m`].
    pub heading_noise_rad_per_sqrt_m: Option<f64>,
    /// See [`OdometryModel::heading_noise_rad_per_sqrt_s`].
    pub heading_noise_rad_per_sqrt_s: Option<f64>,
}

/// `model.range_bearing` as written: each key optional.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RangeBearingSpec {
    /// See [`RangeBearingModel::range_noise_std_m`].
    pub range_noise_std_m: Option<f64>,
    /// See [`RangeBearingModel::bearing_noise_std_rad`].
    pub bearing_noise_std_rad: Option<f64>,
    /// See [`RangeBearingModel::min_range_m`].
    pub min_range_m: Option<f64>,
}

/// The launch config's `model:` section as written: a preset and the keys that override it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelSection {
    /// The base values (default `simulated`).
    pub preset: Option<ModelPreset>,
    /// A YAML file with more of these keys (e.g. written by `brule calibrate`), relative to
    /// the launch config; the keys written in the launch itself win over the file's. Resolved
    /// and merged at load ([`ModelSection::with_file`]).
    pub file: Option<std::path::PathBuf>,
    /// Odometry drift.
    pub odometry: OdometrySpec,
    /// Range/bearing noise.
    pub range_bearing: RangeBearingSpec,
    /// See [`RobotModel::landmark_noise_m_per_sqrt_s`].
    pub landmark_noise_m_per_sqrt_s: Option<f64>,
    /// See [`RobotModel::detection_probability`].
    pub detection_probability: Option<f64>,
}

/// A resolved model and where its values came from (for the run summary: nothing silent).
#[derive(Clone, Debug, PartialEq)]
pub struct ResolvedModel {
    /// The values.
    pub model: RobotModel,
    /// The preset the unwritten keys came from.
    pub preset: ModelPreset,
    /// Keys (`model.` paths) that the launch left out and took from the preset.
    pub from_preset: Vec<&'static str>,
}

impl fmt::Display for ResolvedModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (preset {}", self.model, self.preset.name())?;
        if self.from_preset.is_empty() {
            write!(f, "; every key written in the launch)")
        } else if self.from_preset.len() == KEY_COUNT {
            write!(f, "; no key overridden)")
        } else {
            write!(f, "; from the preset: {})", self.from_preset.join(", "))
        }
    }
}

/// Number of value keys in a `model:` section.
const KEY_COUNT: usize = 10;

impl ModelSection {
    /// These keys over `base`'s: each key written here wins, the others come from `base`.
    pub fn over(self, base: ModelSection) -> ModelSection {
        let o = self.odometry;
        let bo = base.odometry;
        let r = self.range_bearing;
        let br = base.range_bearing;
        ModelSection {
            preset: self.preset.or(base.preset),
            file: self.file.or(base.file),
            odometry: OdometrySpec {
                along_track_noise_m_per_sqrt_m: o
                    .along_track_noise_m_per_sqrt_m
                    .or(bo.along_track_noise_m_per_sqrt_m),
                cross_track_noise_m_per_sqrt_m: o
                    .cross_track_noise_m_per_sqrt_m
                    .or(bo.cross_track_noise_m_per_sqrt_m),
                position_noise_m_per_sqrt_s: o
                    .position_noise_m_per_sqrt_s
                    .or(bo.position_noise_m_per_sqrt_s),
                heading_noise_rad_per_sqrt_m: o
                    .heading_noise_rad_per_sqrt_m
                    .or(bo.heading_noise_rad_per_sqrt_m),
                heading_noise_rad_per_sqrt_s: o
                    .heading_noise_rad_per_sqrt_s
                    .or(bo.heading_noise_rad_per_sqrt_s),
            },
            range_bearing: RangeBearingSpec {
                range_noise_std_m: r.range_noise_std_m.or(br.range_noise_std_m),
                bearing_noise_std_rad: r.bearing_noise_std_rad.or(br.bearing_noise_std_rad),
                min_range_m: r.min_range_m.or(br.min_range_m),
            },
            landmark_noise_m_per_sqrt_s: self
                .landmark_noise_m_per_sqrt_s
                .or(base.landmark_noise_m_per_sqrt_s),
            detection_probability: self.detection_probability.or(base.detection_probability),
        }
    }

    /// With `file` (relative to `launch_dir`) read and merged under these keys; `launch` names
    /// the launch config in errors. The file holds the keys of a `model:` section (not a
    /// `file` of its own).
    pub fn with_file(self, launch: &Path, launch_dir: &Path) -> Result<Self, ConfigError> {
        let Some(rel) = &self.file else {
            return Ok(self);
        };
        let path = if rel.is_absolute() {
            rel.clone()
        } else {
            launch_dir.join(rel)
        };
        if !path.is_file() {
            return Err(ConfigError::invalid(
                launch,
                "model.file",
                format!("model file {} does not exist", path.display()),
            ));
        }
        let from_file: ModelSection = crate::config::load_yaml(&path)?;
        if from_file.file.is_some() {
            return Err(ConfigError::invalid(
                &path,
                "file",
                "a model file cannot name another model file",
            ));
        }
        from_file.validate(&path)?;
        let mut merged = self.over(from_file);
        merged.file = Some(path);
        Ok(merged)
    }

    /// The model these keys give over their preset, and which keys were left to the preset.
    pub fn resolve(&self) -> ResolvedModel {
        let preset = self.preset.unwrap_or_default();
        let mut model = preset.model();
        let mut from_preset = Vec::new();
        let mut take = |key: &'static str, given: Option<f64>, slot: &mut f64| match given {
            Some(v) => *slot = v,
            None => from_preset.push(key),
        };
        let o = &self.odometry;
        let m = &mut model.odometry;
        take(
            "odometry.along_track_noise_m_per_sqrt_m",
            o.along_track_noise_m_per_sqrt_m,
            &mut m.along_track_noise_m_per_sqrt_m,
        );
        take(
            "odometry.cross_track_noise_m_per_sqrt_m",
            o.cross_track_noise_m_per_sqrt_m,
            &mut m.cross_track_noise_m_per_sqrt_m,
        );
        take(
            "odometry.position_noise_m_per_sqrt_s",
            o.position_noise_m_per_sqrt_s,
            &mut m.position_noise_m_per_sqrt_s,
        );
        take(
            "odometry.heading_noise_rad_per_sqrt_m",
            o.heading_noise_rad_per_sqrt_m,
            &mut m.heading_noise_rad_per_sqrt_m,
        );
        take(
            "odometry.heading_noise_rad_per_sqrt_s",
            o.heading_noise_rad_per_sqrt_s,
            &mut m.heading_noise_rad_per_sqrt_s,
        );
        let r = &self.range_bearing;
        let m = &mut model.range_bearing;
        take(
            "range_bearing.range_noise_std_m",
            r.range_noise_std_m,
            &mut m.range_noise_std_m,
        );
        take(
            "range_bearing.bearing_noise_std_rad",
            r.bearing_noise_std_rad,
            &mut m.bearing_noise_std_rad,
        );
        take(
            "range_bearing.min_range_m",
            r.min_range_m,
            &mut m.min_range_m,
        );
        take(
            "landmark_noise_m_per_sqrt_s",
            self.landmark_noise_m_per_sqrt_s,
            &mut model.landmark_noise_m_per_sqrt_s,
        );
        take(
            "detection_probability",
            self.detection_probability,
            &mut model.detection_probability,
        );
        ResolvedModel {
            model,
            preset,
            from_preset,
        }
    }

    /// Checks every written value (noises by [`check_std_dev`], measurement standard
    /// deviations strictly positive, detection probability in (0, 1]), naming `file` and the key.
    pub fn validate(&self, file: &Path) -> Result<(), ConfigError> {
        self.resolve().model.validate(file, "model")
    }
}

impl RobotModel {
    /// Checks every value; `prefix` names the section in errors (`model`).
    pub fn validate(&self, file: &Path, prefix: &str) -> Result<(), ConfigError> {
        let k = |name: &str| format!("{prefix}.{name}");
        let o = &self.odometry;
        for (name, v) in [
            (
                "odometry.along_track_noise_m_per_sqrt_m",
                o.along_track_noise_m_per_sqrt_m,
            ),
            (
                "odometry.cross_track_noise_m_per_sqrt_m",
                o.cross_track_noise_m_per_sqrt_m,
            ),
            (
                "odometry.position_noise_m_per_sqrt_s",
                o.position_noise_m_per_sqrt_s,
            ),
            (
                "odometry.heading_noise_rad_per_sqrt_m",
                o.heading_noise_rad_per_sqrt_m,
            ),
            (
                "odometry.heading_noise_rad_per_sqrt_s",
                o.heading_noise_rad_per_sqrt_s,
            ),
            (
                "landmark_noise_m_per_sqrt_s",
                self.landmark_noise_m_per_sqrt_s,
            ),
        ] {
            check_std_dev(file, &k(name), v, ZeroStd::MeansNoiseless)?;
        }
        check_range(
            file,
            &k("range_bearing.min_range_m"),
            self.range_bearing.min_range_m,
            NOISE_RANGE,
        )?;
        // A zero measurement noise would make R singular: strictly positive.
        check_std_dev(
            file,
            &k("range_bearing.range_noise_std_m"),
            self.range_bearing.range_noise_std_m,
            ZeroStd::Refused,
        )?;
        check_std_dev(
            file,
            &k("range_bearing.bearing_noise_std_rad"),
            self.range_bearing.bearing_noise_std_rad,
            ZeroStd::Refused,
        )?;
        check_range_above(
            file,
            &k("detection_probability"),
            self.detection_probability,
            0.0..=1.0,
        )?;
        Ok(())
    }

    /// The EKF's noise settings: `base`'s update rules (gate, map-load defaults, landmark
    /// handling) with this model's noise.
    pub fn ekf_config(&self, base: crate::estimation::EkfConfig) -> crate::estimation::EkfConfig {
        let o = &self.odometry;
        let r = &self.range_bearing;
        crate::estimation::EkfConfig {
            along_track_noise_m_per_sqrt_m: o.along_track_noise_m_per_sqrt_m,
            cross_track_noise_m_per_sqrt_m: o.cross_track_noise_m_per_sqrt_m,
            pos_noise_m_per_sqrt_s: o.position_noise_m_per_sqrt_s,
            heading_noise_rad_per_sqrt_m: o.heading_noise_rad_per_sqrt_m,
            heading_noise_rad_per_sqrt_s: o.heading_noise_rad_per_sqrt_s,
            landmark_noise_m_per_sqrt_s: self.landmark_noise_m_per_sqrt_s,
            range_noise_std_m: r.range_noise_std_m,
            bearing_noise_std_rad: r.bearing_noise_std_rad,
            min_range_m: r.min_range_m,
            ..base
        }
    }

    /// The planner's motion and sensing models: `base`'s search settings (step sizes, start
    /// std when no estimate is given) with this model's noise, the robot's sensor range (m)
    /// and its cameras' fields of view (`None`: every direction).
    pub fn planning_models(
        &self,
        base: crate::belief::PlanningModels,
        max_sensor_range_m: f64,
        fields_of_view: Option<Vec<crate::belief::FieldOfView>>,
    ) -> crate::belief::PlanningModels {
        let o = &self.odometry;
        let r = &self.range_bearing;
        crate::belief::PlanningModels {
            along_track_noise_m_per_sqrt_m: o.along_track_noise_m_per_sqrt_m,
            cross_track_noise_m_per_sqrt_m: o.cross_track_noise_m_per_sqrt_m,
            time_position_noise_m_per_sqrt_s: o.position_noise_m_per_sqrt_s,
            heading_noise_rad_per_sqrt_m: o.heading_noise_rad_per_sqrt_m,
            heading_noise_rad_per_sqrt_s: o.heading_noise_rad_per_sqrt_s,
            range_noise_std_m: r.range_noise_std_m,
            bearing_noise_std_rad: r.bearing_noise_std_rad,
            min_landmark_range_m: r.min_range_m,
            max_sensor_range_m,
            detection_probability: self.detection_probability,
            camera_fields_of_view: fields_of_view,
            ..base
        }
    }

    /// The simulator's odometry drift equal to this model (the default truth of a simulated
    /// launch: drift x1 is matched).
    pub fn sim_odometry(&self) -> crate::sensors::sim::OdometryNoise {
        let o = &self.odometry;
        crate::sensors::sim::OdometryNoise {
            along_track_noise_m_per_sqrt_m: o.along_track_noise_m_per_sqrt_m,
            cross_track_noise_m_per_sqrt_m: o.cross_track_noise_m_per_sqrt_m,
            position_noise_m_per_sqrt_s: o.position_noise_m_per_sqrt_s,
            heading_noise_rad_per_sqrt_m: o.heading_noise_rad_per_sqrt_m,
            heading_noise_rad_per_sqrt_s: o.heading_noise_rad_per_sqrt_s,
        }
    }

    /// The simulated oracle detector's noise equal to this model.
    pub fn sim_oracle(&self) -> crate::sensors::sim::OracleNoise {
        crate::sensors::sim::OracleNoise {
            range_noise_std_m: self.range_bearing.range_noise_std_m,
            bearing_noise_std_rad: self.range_bearing.bearing_noise_std_rad,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse_yaml;

    #[test]
    fn the_default_model_is_the_simulators_default_truth() {
        let m = RobotModel::default();
        assert_eq!(
            m.sim_odometry(),
            crate::sensors::sim::OdometryNoise::default()
        );
        assert_eq!(m.sim_oracle(), crate::sensors::sim::OracleNoise::default());
    }

    #[test]
    fn presets_are_the_estimators_and_planners_reference_values() {
        let spot = ModelPreset::SpotReference.model();
        let ekf = spot.ekf_config(crate::estimation::EkfConfig::spot());
        assert_eq!(ekf, crate::estimation::EkfConfig::spot());
        let paper = ModelPreset::PaperSimulation.model();
        let ekf = paper.ekf_config(crate::estimation::EkfConfig::default());
        assert_eq!(ekf, crate::estimation::EkfConfig::default());
        let base = crate::belief::PlanningModels::default();
        let planning = paper.planning_models(base.clone(), base.max_sensor_range_m, None);
        assert_eq!(planning, base);
    }

    #[test]
    fn written_keys_override_the_preset_and_the_rest_are_named() {
        let p = Path::new("launch.yaml");
        let s: ModelSection = parse_yaml(
            "preset: spot_reference\nodometry:\n  heading_noise_rad_per_sqrt_s: 0.002\n",
            p,
        )
        .unwrap();
        let r = s.resolve();
        assert_eq!(r.model.odometry.heading_noise_rad_per_sqrt_s, 0.002);
        assert_eq!(r.model.odometry.heading_noise_rad_per_sqrt_m, 1e-4);
        assert_eq!(r.from_preset.len(), KEY_COUNT - 1);
        assert!(
            !r.from_preset
                .contains(&"odometry.heading_noise_rad_per_sqrt_s")
        );
        let line = r.to_string();
        assert!(line.contains("preset spot_reference"), "{line}");
        assert!(line.contains("0.002 rad/sqrt(s)"), "{line}");
        assert_eq!(
            ModelSection::default().resolve().from_preset.len(),
            KEY_COUNT
        );
    }

    #[test]
    fn a_model_file_is_merged_under_the_launchs_own_keys() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("fit.yaml"),
            "odometry:\n  heading_noise_rad_per_sqrt_s: 0.003\n  heading_noise_rad_per_sqrt_m: 0.002\n",
        )
        .unwrap();
        let launch = dir.path().join("l.yaml");
        let s: ModelSection = parse_yaml(
            "file: fit.yaml\nodometry: {heading_noise_rad_per_sqrt_m: 0.005}\n",
            &launch,
        )
        .unwrap();
        let m = s.with_file(&launch, dir.path()).unwrap().resolve().model;
        assert_eq!(m.odometry.heading_noise_rad_per_sqrt_s, 0.003);
        assert_eq!(
            m.odometry.heading_noise_rad_per_sqrt_m, 0.005,
            "the launch's key wins"
        );
        let s: ModelSection = parse_yaml("file: nope.yaml\n", &launch).unwrap();
        let e = s.with_file(&launch, dir.path()).unwrap_err().to_string();
        assert!(e.contains("model.file") && e.contains("nope.yaml"), "{e}");
    }

    #[test]
    fn bad_values_name_the_key() {
        let p = Path::new("launch.yaml");
        for (yaml, key) in [
            (
                "odometry: {along_track_noise_m_per_sqrt_m: -1}",
                "model.odometry.along_track_noise_m_per_sqrt_m",
            ),
            (
                "range_bearing: {range_noise_std_m: 0}",
                "model.range_bearing.range_noise_std_m",
            ),
            (
                "range_bearing: {bearing_noise_std_rad: .nan}",
                "model.range_bearing.bearing_noise_std_rad",
            ),
            ("detection_probability: 0", "model.detection_probability"),
            ("detection_probability: 1.5", "model.detection_probability"),
        ] {
            let s: ModelSection = parse_yaml(yaml, p).unwrap();
            let msg = s.validate(p).unwrap_err().to_string();
            assert!(
                msg.contains(key) && msg.contains("launch.yaml"),
                "{yaml}: {msg}"
            );
        }
        assert!(parse_yaml::<ModelSection>("odometry: {heading: 1}", p).is_err());
        assert!(parse_yaml::<ModelSection>("preset: spot", p).is_err());
    }
}
