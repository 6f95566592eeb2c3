//! The simulated robot (the embedded default): a world of tags with a presence configuration,
//! a unicycle base with actuation noise, drifting odometry, cameras, and fault injection.
//!
//! In: velocity commands through [`SimBase`] (a [`CommandSink`](crate::sensors::CommandSink)).
//! Out: frames through [`SimCamera`]s and readings through [`SimOdometry`] (the
//! [`Camera`](crate::sensors::Camera) and [`Odometry`](crate::sensors::Odometry) traits), the
//! true pose through [`TruthHandle`] (for summaries and logs only: nothing in the stack reads
//! it).
//!
//! [`SimRobot::run`] is the simulation loop. It owns the [`SimClock`]: each physics step it
//! publishes the sensor data due at the current time, wakes the timers, waits for the pipeline
//! to finish with all of it (lock step, [`crate::sensors::clock`]), then integrates the motion
//! under the command in force. Not real time, it runs as fast as the pipeline; real time, it
//! paces each step to the wall clock and stops waiting at the step's deadline, so a slow
//! pipeline drops frames as it would on the robot. Same code either way.

pub mod faults;
pub mod kinematics;
pub mod sources;
pub mod world;

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use parking_lot::Mutex;
use std::time::Duration;

use nalgebra::{Matrix2, Matrix3};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use tokio::sync::{mpsc, watch};

use crate::config::{
    ConfigError, DURATION_RANGE_S, RATE_RANGE_HZ, ZeroStd, check_range, check_range_above,
    check_std_dev,
};

use crate::geometry::Pose2;
use crate::sensors::{BodyTwist, Clock, Frame, Hold, OdometryReading, SimClock};
use crate::types::{OdometrySample, RangeBearing, Stamp};

pub use faults::FaultSpec;
pub use kinematics::{ActuationNoise, OdometryIntegrator, OdometryNoise};
pub use sources::{BaseState, HeldQueue, SimBase, SimCamera, SimOdometry};
pub use world::{SimTag, SimWorld, TagView, ViewCone, default_facing};

/// Noise of the oracle detector (geometric detections without images).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OracleNoise {
    /// Range noise std, m.
    pub range_noise_std_m: f64,
    /// Bearing noise std, rad.
    pub bearing_noise_std_rad: f64,
}

impl Default for OracleNoise {
    fn default() -> Self {
        Self {
            range_noise_std_m: 0.05,
            bearing_noise_std_rad: 0.01,
        }
    }
}

/// How the simulated detector fails (the launch's `sim.detection`): each true detection of a
/// frame is lost with `miss_rate`, and each frame reports with `false_positive_rate` one tag
/// that is not there: a mapped id drawn uniformly from `false_positive_ids`, at a range and
/// bearing drawn uniformly in the camera's view. Both 0 by default (no random draw is made
/// then, so seeded runs are those of a perfect detector).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectionFaults {
    /// Probability that a visible, present tag is not reported in one frame, [0, 1].
    pub miss_rate: f64,
    /// Probability that a frame reports one tag that is not there, [0, 1].
    pub false_positive_rate: f64,
    /// The ids a false positive may carry (filled by the runtime with the map's tag ids).
    #[serde(skip)]
    pub false_positive_ids: Vec<u32>,
}

/// The simulation's physics and noise settings (the `sim:` section of a launch config, minus
/// the world, which the runtime builds from the map).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Physics steps per second, Hz.
    pub physics_rate_hz: f64,
    /// Odometry messages per second, Hz.
    pub odometry_rate_hz: f64,
    /// Actuation noise of the base.
    pub actuation: ActuationNoise,
    /// Odometry drift of the simulated world. `None` (the key left out): the robot model's
    /// (`model:`; a launch fills it in at load, so that drift x1 is matched), else
    /// [`OdometryNoise::default`].
    pub odometry: Option<OdometryNoise>,
    /// Oracle detector noise. `None`: the robot model's range/bearing noise, as `odometry`.
    pub oracle: Option<OracleNoise>,
    /// Detector misses and false positives (written as the launch's `sim.detection`, not
    /// under `sim.physics`; the runtime copies it here).
    #[serde(skip)]
    pub detection: DetectionFaults,
    /// Faults to inject.
    pub faults: Vec<FaultSpec>,
    /// Stop the simulation after this much simulated time, s.
    pub max_duration_s: f64,
    /// Delay between a velocity command's stamp and its effect on the base, s (0 to
    /// [`MAX_ACTUATION_LAG_S`]; default 0: at once). `brule simulate --actuation-lag-s`
    /// overrides it.
    pub actuation_lag_s: f64,
}

/// Longest actuation lag accepted, s: beyond it no controller of the stack stays stable.
pub const MAX_ACTUATION_LAG_S: f64 = 2.0;

impl SimParams {
    /// The odometry drift in force (see [`SimParams::odometry`]).
    pub fn odometry_noise(&self) -> OdometryNoise {
        self.odometry.unwrap_or_default()
    }

    /// The oracle detector's noise in force (see [`SimParams::oracle`]).
    pub fn oracle_noise(&self) -> OracleNoise {
        self.oracle.unwrap_or_default()
    }
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            physics_rate_hz: 100.0,
            odometry_rate_hz: 50.0,
            actuation: ActuationNoise::default(),
            odometry: None,
            oracle: None,
            detection: DetectionFaults::default(),
            faults: Vec::new(),
            max_duration_s: 600.0,
            actuation_lag_s: 0.0,
        }
    }
}

impl SimParams {
    /// The simulation's physics, noise and faults. Rates at most 10 kHz and the run at most a
    /// day, so a simulation ends; fault times within the run's day; noise by [`check_std_dev`]; the
    /// actuation lag 0 to [`crate::sensors::sim::MAX_ACTUATION_LAG_S`].
    pub fn validate(&self, n_cameras: usize, file: &Path) -> Result<(), ConfigError> {
        let p = self;
        let k = |f: &str| format!("sim.physics.{f}");
        check_range_above(
            file,
            &k("physics_rate_hz"),
            p.physics_rate_hz,
            RATE_RANGE_HZ,
        )?;
        check_range_above(
            file,
            &k("odometry_rate_hz"),
            p.odometry_rate_hz,
            RATE_RANGE_HZ,
        )?;
        check_range_above(
            file,
            &k("max_duration_s"),
            p.max_duration_s,
            DURATION_RANGE_S,
        )?;
        check_range(
            file,
            &k("actuation_lag_s"),
            p.actuation_lag_s,
            0.0..=MAX_ACTUATION_LAG_S,
        )?;
        let a = &p.actuation;
        let o = &p.odometry_noise();
        let oracle = p.oracle_noise();
        for (name, v) in [
            ("actuation.linear_scale_std", a.linear_scale_std),
            ("actuation.linear_std_mps", a.linear_std_mps),
            ("actuation.angular_scale_std", a.angular_scale_std),
            ("actuation.angular_std_radps", a.angular_std_radps),
            (
                "odometry.along_track_noise_m_per_sqrt_m",
                o.along_track_noise_m_per_sqrt_m,
            ),
            (
                "odometry.cross_track_noise_m_per_sqrt_m",
                o.cross_track_noise_m_per_sqrt_m,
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
                "odometry.position_noise_m_per_sqrt_s",
                o.position_noise_m_per_sqrt_s,
            ),
        ] {
            check_std_dev(file, &k(name), v, ZeroStd::MeansNoiseless)?;
        }
        check_std_dev(
            file,
            &k("oracle.range_noise_std_m"),
            oracle.range_noise_std_m,
            ZeroStd::Refused,
        )?;
        check_std_dev(
            file,
            &k("oracle.bearing_noise_std_rad"),
            oracle.bearing_noise_std_rad,
            ZeroStd::Refused,
        )?;
        for (i, f) in p.faults.iter().enumerate() {
            let fk = |x: &str| format!("sim.physics.faults[{i}].{x}");
            use FaultSpec as F;
            if let F::CameraBlackout {
                camera: Some(c), ..
            } = *f
                && c >= n_cameras
            {
                return Err(ConfigError::invalid(
                    file,
                    fk("camera"),
                    format!("camera {c} does not exist ({n_cameras} cameras)"),
                ));
            }
            match *f {
                F::CameraBlackout {
                    start_s,
                    duration_s,
                    ..
                }
                | F::OdometryFreeze {
                    start_s,
                    duration_s,
                }
                | F::OdometryNan {
                    start_s,
                    duration_s,
                } => {
                    check_range(file, &fk("start_s"), start_s, DURATION_RANGE_S)?;
                    check_range_above(file, &fk("duration_s"), duration_s, DURATION_RANGE_S)?;
                }
                F::ClockJump { at_s, jump_s } => {
                    check_range(file, &fk("at_s"), at_s, DURATION_RANGE_S)?;
                    // A jump of at most an hour either way: enough to test every stale-data
                    // check, short enough that a simulated clock catches up.
                    check_range(file, &fk("jump_s"), jump_s, -3600.0..=3600.0)?;
                }
            }
        }
        Ok(())
    }
}

/// A simulated camera's geometry and rate.
#[derive(Clone, Debug, PartialEq)]
pub struct SimCameraSpec {
    /// Name (for logs).
    pub name: String,
    /// Frames per second, Hz.
    pub rate_hz: f64,
    /// What it can see (for the oracle detector).
    pub cone: ViewCone,
}

/// Why a simulated camera made no frame (the simulation logs it and skips the frame).
#[derive(Debug, thiserror::Error)]
pub enum FrameRenderError {
    /// The renderer has no camera of this index.
    #[error("no renderer for camera {camera} ({cameras} cameras)")]
    NoSuchCamera {
        /// The index asked for.
        camera: usize,
        /// How many cameras the renderer has.
        cameras: usize,
    },
    /// The scene could not be rendered (bad render options, a camera model that cannot
    /// project).
    #[error("camera `{camera}`: render: {source}")]
    Render {
        /// The camera's name.
        camera: String,
        /// The renderer's error (boxed: renderers are plugged in from above the simulator,
        /// e.g. `perception::render` through the runtime, and the simulator does not name
        /// their error types).
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The rendered image does not make a frame (too large, bad size).
    #[error("camera `{camera}`: {source}")]
    Frame {
        /// The camera's name.
        camera: String,
        /// Why.
        source: crate::sensors::FrameError,
    },
}

/// Makes the image of one camera at one instant.
pub trait FrameRenderer: Send {
    /// The frame camera `camera` sees from `world_from_robot` at `stamp`.
    fn render(
        &mut self,
        camera: usize,
        stamp: Stamp,
        world_from_robot: &Pose2,
        world: &SimWorld,
    ) -> Result<Frame, FrameRenderError>;
}

/// A renderer of small blank frames, for the oracle detector (which needs no pixels).
#[derive(Clone, Copy, Debug, Default)]
pub struct BlankRenderer;

impl FrameRenderer for BlankRenderer {
    fn render(
        &mut self,
        camera: usize,
        stamp: Stamp,
        _: &Pose2,
        _: &SimWorld,
    ) -> Result<Frame, FrameRenderError> {
        Frame::mono8(stamp, camera, 8, 8, 8, vec![128; 64]).map_err(|source| {
            FrameRenderError::Frame {
                camera: format!("camera{camera}"),
                source,
            }
        })
    }
}

/// Geometric detections of each simulated frame, keyed by (camera, stamp), filled by the
/// simulation and taken by the oracle detector.
#[derive(Clone, Debug, Default)]
pub struct OracleStore {
    inner: Arc<Mutex<OracleMap>>,
}

/// Detections by (camera, stamp ns).
type OracleMap = BTreeMap<(usize, i64), Vec<RangeBearing>>;

impl OracleStore {
    /// Stores the detections of a frame (and forgets entries more than 60 s older).
    pub fn put(&self, camera: usize, stamp: Stamp, obs: Vec<RangeBearing>) {
        let mut m = self.inner.lock();
        let horizon = stamp.nanos.saturating_sub(60_000_000_000);
        m.retain(|(_, t), _| *t >= horizon);
        m.insert((camera, stamp.nanos), obs);
    }
    /// Takes the detections of a frame (`None` if this frame is unknown).
    pub fn take(&self, camera: usize, stamp: Stamp) -> Option<Vec<RangeBearing>> {
        self.inner.lock().remove(&(camera, stamp.nanos))
    }
}

/// The true state, readable while the simulation runs.
#[derive(Clone, Debug, Default)]
pub struct TruthHandle {
    inner: Arc<Mutex<Truth>>,
}

/// The true state of the simulated robot.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Truth {
    /// Latest stamp.
    pub stamp: Stamp,
    /// True `world_from_robot`.
    pub world_from_robot: Pose2,
    /// Simulated motion time, s (excludes clock jumps).
    pub motion_time_s: f64,
    /// Path driven, m.
    pub distance_m: f64,
    /// Frames published per camera.
    pub frames_published: Vec<u64>,
    /// Frames the simulation could not queue (consumer too slow) per camera.
    pub frames_dropped_at_source: Vec<u64>,
    /// Odometry readings published.
    pub odometry_published: u64,
    /// Steps where the pipeline was busy for more than [`SLOW_STEP_WARNING_S`] of wall time
    /// (simulated time waited for it; not real time).
    pub stalls: u64,
    /// Whether `max_duration_s` ran out.
    pub timed_out: bool,
}

impl TruthHandle {
    /// A snapshot.
    pub fn get(&self) -> Truth {
        self.inner.lock().clone()
    }
    fn update(&self, f: impl FnOnce(&mut Truth)) {
        f(&mut self.inner.lock())
    }
}

/// Everything the stack sees of the simulated robot.
pub struct SimParts {
    /// The loop (run it with [`SimRobot::run`]).
    pub robot: SimRobot,
    /// One camera source per camera.
    pub cameras: Vec<SimCamera>,
    /// The odometry source.
    pub odometry: SimOdometry,
    /// The command sink.
    pub base: SimBase,
    /// Geometric detections for the oracle detector.
    pub oracle: OracleStore,
    /// The true state.
    pub truth: TruthHandle,
    /// The clock (shared with every task).
    pub clock: SimClock,
}

/// The simulation loop and its state.
pub struct SimRobot {
    params: SimParams,
    world: SimWorld,
    cameras: Vec<SimCameraSpec>,
    renderer: Box<dyn FrameRenderer>,
    rng: ChaCha8Rng,
    world_from_robot: Pose2,
    odom: OdometryIntegrator,
    last_odom: Option<OdometryReading>,
    odom_tx: mpsc::Sender<(OdometryReading, Hold)>,
    cam_txs: Vec<mpsc::Sender<(Frame, Hold)>>,
    base: SimBase,
    oracle: OracleStore,
    truth: TruthHandle,
    clock: SimClock,
}

/// Wall time after which a simulation step still waiting for the pipeline is reported, s.
pub const SLOW_STEP_WARNING_S: f64 = 20.0;

/// Queue depth between the simulation and each source (frames beyond it are dropped and
/// counted at the source).
const SOURCE_QUEUE_DEPTH: usize = 4;

impl SimRobot {
    /// Builds the simulated robot at `world_from_robot_start`, its clock starting at `start`.
    pub fn build(
        params: SimParams,
        world: SimWorld,
        cameras: Vec<SimCameraSpec>,
        renderer: Box<dyn FrameRenderer>,
        world_from_robot_start: Pose2,
        start: Stamp,
        seed: u64,
    ) -> SimParts {
        let clock = SimClock::new(start);
        let (odom_tx, odom_rx) = mpsc::channel(SOURCE_QUEUE_DEPTH);
        let mut cam_txs = Vec::new();
        let mut sources = Vec::new();
        for (i, c) in cameras.iter().enumerate() {
            let (tx, rx) = mpsc::channel(SOURCE_QUEUE_DEPTH);
            cam_txs.push(tx);
            sources.push(SimCamera::new(i, c.name.clone(), rx));
        }
        let base = SimBase::with_lag(params.actuation_lag_s);
        let oracle = OracleStore::default();
        let truth = TruthHandle::default();
        truth.update(|t| {
            t.stamp = start;
            t.world_from_robot = world_from_robot_start;
            t.frames_published = vec![0; cameras.len()];
            t.frames_dropped_at_source = vec![0; cameras.len()];
        });
        let robot = SimRobot {
            params,
            world,
            cameras,
            renderer,
            rng: ChaCha8Rng::seed_from_u64(seed),
            world_from_robot: world_from_robot_start,
            odom: OdometryIntegrator::default(),
            last_odom: None,
            odom_tx,
            cam_txs,
            base: base.clone(),
            oracle: oracle.clone(),
            truth: truth.clone(),
            clock: clock.clone(),
        };
        SimParts {
            robot,
            cameras: sources,
            odometry: SimOdometry::new(odom_rx),
            base,
            oracle,
            truth,
            clock,
        }
    }

    fn publish_odometry(&mut self, now: Stamp, motion_s: f64, twist: (f64, f64)) {
        let nan = self
            .params
            .faults
            .iter()
            .any(|f| matches!(f, FaultSpec::OdometryNan { .. }) && f.active_at(motion_s));
        let frozen = self
            .params
            .faults
            .iter()
            .any(|f| matches!(f, FaultSpec::OdometryFreeze { .. }) && f.active_at(motion_s));
        let reading = if frozen && self.last_odom.is_some() {
            self.last_odom.clone()
        } else if nan {
            let mut p = self.odom.odom_from_robot;
            p.translation.vector.x = f64::NAN;
            p.translation.vector.y = f64::NAN;
            Some(OdometryReading {
                sample: OdometrySample {
                    stamp: now,
                    odom_from_robot: p,
                },
                covariance_body: Matrix3::from_element(f64::NAN),
                twist: Some(BodyTwist {
                    linear_mps: f64::NAN,
                    angular_radps: f64::NAN,
                }),
            })
        } else {
            let r = OdometryReading {
                sample: OdometrySample {
                    stamp: now,
                    odom_from_robot: self.odom.odom_from_robot,
                },
                covariance_body: self.odom.covariance_body,
                twist: Some(BodyTwist {
                    linear_mps: twist.0,
                    angular_radps: twist.1,
                }),
            };
            self.last_odom = Some(r.clone());
            Some(r)
        };
        if let Some(r) = reading
            && self.odom_tx.try_send((r, self.clock.hold())).is_ok()
        {
            self.truth.update(|t| t.odometry_published += 1);
        }
    }

    fn publish_frame(&mut self, i: usize, now: Stamp, motion_s: f64) {
        if self.params.faults.iter().any(|f| f.blacks_out(i, motion_s)) {
            return;
        }
        let Some(spec) = self.cameras.get(i) else {
            return;
        };
        let cone = spec.cone;
        let frame = match self
            .renderer
            .render(i, now, &self.world_from_robot, &self.world)
        {
            Ok(f) => f,
            Err(e) => {
                tracing::error!(camera = i, "sim: cannot render a frame: {e}");
                return;
            }
        };
        let o = self.params.oracle_noise();
        let cov = Matrix2::new(
            o.range_noise_std_m.powi(2),
            0.0,
            0.0,
            o.bearing_noise_std_rad.powi(2),
        );
        let mut obs = self
            .world
            .visible(&self.world_from_robot, &cone, i, now, cov);
        for ob in &mut obs {
            ob.range_m += gauss(&mut self.rng, o.range_noise_std_m);
            ob.bearing_rad = crate::geometry::wrap_angle(
                ob.bearing_rad + gauss(&mut self.rng, o.bearing_noise_std_rad),
            );
        }
        let faults = &self.params.detection;
        if faults.miss_rate > 0.0 {
            let p = faults.miss_rate.clamp(0.0, 1.0);
            obs.retain(|_| !self.rng.random_bool(p));
        }
        if faults.false_positive_rate > 0.0
            && !faults.false_positive_ids.is_empty()
            && self
                .rng
                .random_bool(faults.false_positive_rate.clamp(0.0, 1.0))
        {
            let ids = &faults.false_positive_ids;
            let id = ids[self.rng.random_range(0..ids.len())];
            let range_m = self.rng.random_range(0.3..cone.max_range_m.max(0.31));
            let local = self
                .rng
                .random_range(-cone.half_fov_rad..=cone.half_fov_rad.max(0.0));
            obs.push(RangeBearing {
                stamp: now,
                camera: i,
                tag_id: id,
                range_m,
                bearing_rad: crate::geometry::wrap_angle(
                    cone.robot_from_camera.rotation.angle() + local,
                ),
                covariance: cov,
            });
        }
        self.oracle.put(i, now, obs);
        let Some(tx) = self.cam_txs.get(i) else {
            return;
        };
        let sent = tx.try_send((frame, self.clock.hold())).is_ok();
        self.truth.update(|t| {
            let v = if sent {
                &mut t.frames_published
            } else {
                &mut t.frames_dropped_at_source
            };
            if let Some(c) = v.get_mut(i) {
                *c += 1;
            }
        });
    }

    /// Runs until `stop` turns true, every sender side is gone, the stack stops the base
    /// ([`CommandSink::stop`](crate::sensors::CommandSink::stop)), or `max_duration_s` passes.
    /// `realtime`: pace to the wall clock. Returns the final true state.
    pub async fn run(mut self, realtime: bool, mut stop: watch::Receiver<bool>) -> Truth {
        let clock = self.clock.clone();
        let rate = if self.params.physics_rate_hz.is_finite() && self.params.physics_rate_hz > 0.0 {
            self.params.physics_rate_hz
        } else {
            100.0
        };
        let dt = 1.0 / rate;
        // At least 1 ns, so that simulated time always advances.
        let dt_ns = ((dt * 1e9).round() as i64).max(1);
        let odom_period_ns = period_ns(self.params.odometry_rate_hz);
        let cam_periods: Vec<i64> = self.cameras.iter().map(|c| period_ns(c.rate_hz)).collect();
        // Spread the cameras over their period so frames do not all land on one step.
        let n_cam = cam_periods.len().max(1) as i64;
        let mut next_cam: Vec<i64> = cam_periods
            .iter()
            .enumerate()
            .map(|(i, p)| {
                // In i128: a period near i64::MAX (a rate near zero) times i cannot overflow.
                i64::try_from(i128::from(*p) * i as i128 / i128::from(n_cam)).unwrap_or(i64::MAX)
            })
            .collect();
        let mut next_odom: i64 = 0;
        let mut motion_ns: i64 = 0;
        let mut offset_ns: i64 = clock.now().nanos;
        let max_ns = (self.params.max_duration_s * 1e9) as i64;
        let wall0 = tokio::time::Instant::now();
        let mut twist = (0.0, 0.0);
        let mut distance = 0.0;
        loop {
            if *stop.borrow() {
                break;
            }
            if motion_ns > max_ns {
                self.truth.update(|t| t.timed_out = true);
                break;
            }
            let now = Stamp {
                nanos: motion_ns.saturating_add(offset_ns),
            };
            let motion_s = motion_ns as f64 * 1e-9;
            if motion_ns >= next_odom {
                self.publish_odometry(now, motion_s, twist);
                next_odom = next_odom.saturating_add(odom_period_ns);
            }
            for i in 0..next_cam.len() {
                if motion_ns >= next_cam[i] {
                    self.publish_frame(i, now, motion_s);
                    next_cam[i] = next_cam[i].saturating_add(cam_periods[i]);
                }
            }
            if !realtime {
                // Let the pipeline take in the data of `now` before any timer at `now` fires,
                // so the executor's tick at `now` always sees the estimate with that data,
                // whatever order tokio runs the tasks in: runs repeat exactly for a seed.
                wait_idle_or_stop(&clock, &self.truth, &mut stop).await;
            }
            clock.fire_due();
            if realtime {
                let deadline =
                    wall0 + Duration::from_nanos(motion_ns.saturating_add(dt_ns).max(0) as u64);
                tokio::select! {
                    _ = clock.wait_idle() => {}
                    _ = tokio::time::sleep_until(deadline) => {}
                    _ = stop.changed() => {}
                }
                tokio::select! {
                    _ = tokio::time::sleep_until(deadline) => {}
                    _ = stop.changed() => {}
                }
            } else {
                wait_idle_or_stop(&clock, &self.truth, &mut stop).await;
            }
            if self.odom_tx.is_closed() && self.cam_txs.iter().all(|t| t.is_closed()) {
                break;
            }
            // The stack stopped the robot at `now` (its run is over): the world stops there
            // too, at the same instant in every run of a seed, so nothing after the end (one
            // more physics step, more data) depends on how fast the stack shuts down.
            if self.base.stopped() {
                break;
            }
            // Physics under the command in force at `now`.
            let cmd = self.base.speeds_at(now);
            let (v, w) = kinematics::actuate(&self.params.actuation, cmd, &mut self.rng);
            twist = (v, w);
            let inc = kinematics::unicycle_increment(v, w, dt);
            self.world_from_robot *= inc;
            distance += (v * dt).abs();
            let odom_noise = self.params.odometry_noise();
            self.odom.step(&odom_noise, &inc, dt, &mut self.rng);
            let before_s = motion_s;
            motion_ns = motion_ns.saturating_add(dt_ns);
            let after_s = motion_ns as f64 * 1e-9;
            let mut backwards = false;
            for f in &self.params.faults {
                if let FaultSpec::ClockJump { at_s, jump_s } = *f
                    && at_s > before_s
                    && at_s <= after_s
                {
                    tracing::warn!("sim: injected clock jump of {jump_s} s at {at_s} s");
                    // Saturating: a finite but huge jump (1e300 s) pins the clock, no overflow.
                    offset_ns = offset_ns.saturating_add((jump_s * 1e9).round() as i64);
                    backwards |= jump_s < 0.0;
                }
            }
            let t = Stamp {
                nanos: motion_ns.saturating_add(offset_ns),
            };
            if backwards {
                clock.set_time(t);
            } else {
                clock.set_time_quiet(t);
            }
            let pose = self.world_from_robot;
            self.truth.update(|tr| {
                tr.stamp = t;
                tr.world_from_robot = pose;
                tr.motion_time_s = after_s;
                tr.distance_m = distance;
            });
        }
        self.truth.get()
    }
}

/// Waits until the pipeline has done all the work in flight (no hold alive), or `stop`.
///
/// Simulated time never moves on while work is in flight, however long it takes: a plan
/// can take minutes on a loaded machine, and moving on without it would make the run
/// depend on the machine (an earlier 20 s timeout here did exactly that, and cost 20 s
/// whenever planning took longer). A wait longer than [`SLOW_STEP_WARNING_S`] is
/// reported once per step and counted in [`Truth::stalls`].
async fn wait_idle_or_stop(
    clock: &SimClock,
    truth: &TruthHandle,
    stop: &mut watch::Receiver<bool>,
) {
    let idle = clock.wait_idle();
    tokio::pin!(idle);
    let mut warned = false;
    loop {
        tokio::select! {
            () = &mut idle => return,
            r = stop.changed() => {
                if r.is_err() || *stop.borrow() {
                    return;
                }
            }
            () = tokio::time::sleep(Duration::from_secs_f64(SLOW_STEP_WARNING_S)), if !warned => {
                warned = true;
                tracing::warn!(
                    busy = clock.busy(),
                    "sim: the pipeline has been busy for {SLOW_STEP_WARNING_S} s of wall time \
                     (simulated time waits for it)"
                );
                truth.update(|t| t.stalls += 1);
            }
        }
    }
}

fn period_ns(rate_hz: f64) -> i64 {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        ((1e9 / rate_hz).round() as i64).max(1)
    } else {
        i64::MAX / 4
    }
}

fn gauss(rng: &mut dyn Rng, std: f64) -> f64 {
    if std > 0.0 && std.is_finite() {
        Normal::new(0.0, std).map(|n| n.sample(rng)).unwrap_or(0.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose;
    use crate::sensors::{Camera, CommandSink, Odometry, Ticker, VelocityCommand};
    use nalgebra::Point2;

    fn cone() -> ViewCone {
        ViewCone {
            robot_from_camera: Pose2::identity(),
            half_fov_rad: 0.8,
            max_range_m: 5.0,
            max_incidence_rad: 1.4,
        }
    }

    fn parts(faults: Vec<FaultSpec>) -> SimParts {
        let world = SimWorld {
            tags: vec![SimTag {
                id: 7,
                position: Point2::new(3.0, 0.0),
                facing_rad: std::f64::consts::PI,
                size_m: 0.2,
                height_m: 0.5,
                present: true,
            }],
        };
        let params = SimParams {
            faults,
            max_duration_s: 5.0,
            ..Default::default()
        };
        SimRobot::build(
            params,
            world,
            vec![SimCameraSpec {
                name: "front".into(),
                rate_hz: 10.0,
                cone: cone(),
            }],
            Box::new(BlankRenderer),
            pose(0.0, 0.0, 0.0),
            Stamp::default(),
            3,
        )
    }

    /// A tiny stand-in pipeline: a controller at 20 Hz commanding 0.5 m/s forward, and
    /// consumers counting odometry and frames. Returns (odometry stamps, frame stamps, truth).
    async fn drive(
        faults: Vec<FaultSpec>,
        duration_s: f64,
    ) -> (Vec<OdometryReading>, Vec<Stamp>, Truth) {
        let p = parts(faults);
        let (stop_tx, stop_rx) = watch::channel(false);
        let clock: Arc<dyn Clock> = Arc::new(p.clock.clone());
        let mut base = p.base.clone();
        let mut t = Ticker::new(clock.clone(), 0.05);
        let ctl = tokio::spawn({
            async move {
                loop {
                    let now = t.tick().await;
                    if now.as_secs_f64() >= duration_s {
                        let _ = stop_tx.send(true);
                        break;
                    }
                    let _ = base.send_velocity(&VelocityCommand {
                        stamp: now,
                        expires_at: now.plus_secs(0.6),
                        linear_mps: 0.5,
                        angular_radps: 0.0,
                    });
                }
            }
        });
        let mut odo = p.odometry;
        let odo_task = tokio::spawn(async move {
            let mut v = Vec::new();
            while let Ok(Some(r)) = odo.next_reading().await {
                v.push(r);
            }
            v
        });
        let mut cams = p.cameras;
        let mut cam = cams.remove(0);
        let oracle = p.oracle.clone();
        let cam_task = tokio::spawn(async move {
            let mut v = Vec::new();
            while let Ok(Some(f)) = cam.next_frame().await {
                assert!(oracle.take(f.camera(), f.stamp()).is_some());
                v.push(f.stamp());
            }
            v
        });
        let truth = p.robot.run(false, stop_rx).await;
        ctl.await.unwrap();
        (odo_task.await.unwrap(), cam_task.await.unwrap(), truth)
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn lock_step_sim_is_deterministic_and_publishes_at_the_configured_rates() {
        let (odo, frames, truth) = drive(vec![], 2.0).await;
        // 50 Hz odometry and 10 Hz frames over 2 s (inclusive of t = 0).
        assert!((100..=102).contains(&odo.len()), "{}", odo.len());
        assert!((20..=21).contains(&frames.len()), "{}", frames.len());
        // 0.5 m/s for ~2 s (the first command arrives in the first step), with 5 % noise.
        assert!(
            (truth.distance_m - 1.0).abs() < 0.15,
            "{}",
            truth.distance_m
        );
        let (odo2, _, truth2) = drive(vec![], 2.0).await;
        assert_eq!(truth, truth2);
        assert_eq!(odo, odo2);
        // Odometry stamps strictly increase.
        assert!(
            odo.windows(2)
                .all(|w| w[0].sample.stamp < w[1].sample.stamp)
        );
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn faults_freeze_nan_blackout_and_clock_jump_show_in_the_streams() {
        let faults = vec![
            FaultSpec::OdometryFreeze {
                start_s: 0.5,
                duration_s: 0.2,
            },
            FaultSpec::OdometryNan {
                start_s: 1.0,
                duration_s: 0.1,
            },
            FaultSpec::CameraBlackout {
                camera: None,
                start_s: 1.2,
                duration_s: 0.5,
            },
            FaultSpec::ClockJump {
                at_s: 1.8,
                jump_s: 3.0,
            },
        ];
        let (odo, frames, _) = drive(faults, 5.0).await;
        let at = |s: f64| Stamp::from_secs_f64(s);
        // Frozen: readings in [0.5, 0.7) repeat one old stamp.
        let frozen: Vec<&OdometryReading> = odo
            .iter()
            .filter(|r| r.sample.stamp < at(0.5) && r.sample.stamp >= at(0.48))
            .collect();
        assert!(frozen.len() >= 10, "{}", frozen.len());
        // NaN readings around 1.0 s.
        let nans = odo.iter().filter(|r| !r.is_finite()).count();
        assert_eq!(nans, 5);
        // No frames stamped in the blackout.
        assert!(!frames.iter().any(|s| *s >= at(1.2) && *s < at(1.7)));
        // Nothing stamped between 1.8 s and 4.8 s: the clock jumped.
        assert!(
            !odo.iter()
                .any(|r| r.sample.stamp > at(1.81) && r.sample.stamp < at(4.79))
        );
        assert!(odo.iter().any(|r| r.sample.stamp > at(4.8)));
    }

    /// Config values that pass validation (positive, finite) but are extreme: a camera rate
    /// near zero (period near i64::MAX ns) on several cameras, a huge clock jump, a physics
    /// rate whose step rounds to 0 ns. The loop must neither overflow nor stall.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn extreme_rates_and_clock_jumps_neither_overflow_nor_stall() {
        let spec = |name: &str| SimCameraSpec {
            name: name.into(),
            rate_hz: 1e-15,
            cone: cone(),
        };
        let params = SimParams {
            physics_rate_hz: 1e12,
            faults: vec![FaultSpec::ClockJump {
                at_s: 1e-7,
                jump_s: 1e300,
            }],
            max_duration_s: 1e-6,
            ..Default::default()
        };
        let p = SimRobot::build(
            params,
            SimWorld::default(),
            vec![spec("a"), spec("b"), spec("c"), spec("d"), spec("e")],
            Box::new(BlankRenderer),
            pose(0.0, 0.0, 0.0),
            Stamp::default(),
            1,
        );
        let (_stop_tx, stop_rx) = watch::channel(false);
        // Nobody reads the cameras: their frames are dropped at the source.
        drop(p.cameras);
        let mut odo = p.odometry;
        let drain = tokio::spawn(async move {
            let mut n = 0u64;
            while let Ok(Some(_)) = odo.next_reading().await {
                n += 1;
            }
            n
        });
        let truth = p.robot.run(false, stop_rx).await;
        assert!(truth.timed_out);
        assert_eq!(truth.stalls, 0);
        // 1 us of motion at 1 ns steps: it advanced to the end.
        assert!(truth.motion_time_s > 1e-6, "{}", truth.motion_time_s);
        // Only camera 0 is due before its (astronomical) period: one frame, at t = 0.
        assert_eq!(
            truth.frames_published.iter().sum::<u64>()
                + truth.frames_dropped_at_source.iter().sum::<u64>(),
            1
        );
        assert_eq!(truth.stamp.nanos, i64::MAX);
        drain.abort();
    }
}
