//! One run of `brule trial --hil`: the trial's run through two processes over DDS instead of
//! one simulated pipeline. The simulator is a child `brule simulate` process (the run's world,
//! seed and presence written into its own config file); the robot side is `brule run`'s code
//! ([`run_launch`]) in the trial's process on the robot-side launch (`robot.kind: ros`),
//! subscribed to the simulator's true pose so that its run log holds it and the analysis
//! reports the true goal error.
//!
//! Isolation: both participants are restricted to 127.0.0.1 and each run has its own DDS
//! domain ([`domain_of_run`]), and the trial refuses to start outside a private network
//! namespace ([`crate::ros::netns::check_private_loopback_netns`]; the CLI creates one), so no
//! traffic leaves the machine and nothing else on it (another trial, a real robot's driver on
//! domain 0) hears the simulated sensors or the commands.
//!
//! Timing: the run is real time over DDS, so a seeded HIL run does not repeat bit for bit
//! (message arrival, and so which frame and odometry reading each control tick sees, depends
//! on the scheduler); the in-process trial does.
//!
//! In: the simulator-side launch (drift scale applied), the robot-side launch, the run's
//! settings ([`HilRun`]). Out: the robot's [`RunSummary`] and its log; the simulator's config,
//! stdout and stderr next to the logs (`OUT/hil/<run id>-sim.*`), so a run can be repeated by
//! hand.

use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use tokio::sync::watch;

use super::GROUND_TRUTH_TOPIC;
use crate::runtime::{Launch, PlannerKind, RunOptions, RunSummary, RuntimeError, run_launch};

/// DDS domain of the first run; run `k` uses [`domain_of_run`].
pub const FIRST_DOMAIN_ID: u16 = 10;

/// Distinct domains cycled through by the runs (10 ..= 209: inside ROS 2's usual 0 ..= 232).
pub const DOMAIN_COUNT: u16 = 200;

/// How long the simulator may take to stop after its standard input closes, s; then it is
/// killed (it is our child: we end it by its own handle).
pub const SIMULATOR_STOP_TIMEOUT_S: f64 = 10.0;

/// The DDS domain of the trial's `k`-th run (counted over every planner): consecutive runs
/// differ, so a simulator that is still shutting down cannot feed the next run's robot.
pub fn domain_of_run(k: usize) -> u16 {
    FIRST_DOMAIN_ID + (k % usize::from(DOMAIN_COUNT)) as u16
}

/// Why a HIL run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum HilRunError {
    /// The robot side failed to start or run.
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    /// A file of the run could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The simulator's config could not be written as YAML.
    #[error("writing the simulator's config {}: {message}", path.display())]
    Yaml {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The simulator process could not be started.
    #[error("cannot start the simulator `{} simulate`: {source}", exe.display())]
    Spawn {
        /// The binary.
        exe: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The simulator ended before the robot side did.
    #[error(
        "the simulator of run {run_id} exited early ({status}); its stderr is in {}",
        stderr.display()
    )]
    SimulatorExited {
        /// The run.
        run_id: String,
        /// Its exit status.
        status: String,
        /// Its stderr file.
        stderr: PathBuf,
    },
    /// The two configs cannot talk to each other.
    #[error("{0}")]
    Mismatch(String),
}

/// The two sides of a HIL trial.
#[derive(Clone, Debug)]
pub struct HilSides {
    /// The robot side (`robot.kind: ros`), run in this process as `brule run` would.
    pub robot: Launch,
    /// The `brule` binary started as `brule simulate`.
    pub exe: PathBuf,
    /// The robot driver the simulator plays (`brule simulate --profile`), if any.
    pub profile: Option<super::spot_driver::DriverProfile>,
}

/// One run's settings.
#[derive(Clone, Debug)]
pub struct HilRun<'a> {
    /// The simulator side (the trial's config, drift scale applied).
    pub sim: &'a Launch,
    /// Run id (log stem).
    pub run_id: &'a str,
    /// Planner of the robot side.
    pub planner: PlannerKind,
    /// Noise seed of the simulator (and recorded by the robot side).
    pub seed: u64,
    /// Tags physically present in the simulated world.
    pub present_ids: Vec<u32>,
    /// Tags the robot's estimator ignores.
    pub masked_ids: Vec<u32>,
    /// The robot's log path (a rosbag2 directory is made from it).
    pub log: PathBuf,
    /// Directory for the simulator's config and output.
    pub work_dir: &'a Path,
    /// DDS domain of this run.
    pub domain_id: u16,
}

/// Checks that the two sides publish and subscribe the same topics with the same types and
/// cameras; the error names both files and the topic.
pub fn check_sides_match(sim: &Launch, robot: &Launch) -> Result<(), HilRunError> {
    let (Some(s), Some(r)) = (&sim.config.ros, &robot.config.ros) else {
        return Err(HilRunError::Mismatch(format!(
            "{} and {} both need a `ros:` section",
            sim.file.display(),
            robot.file.display()
        )));
    };
    let differ = |what: &str, a: &str, b: &str| {
        HilRunError::Mismatch(format!(
            "{what}: the simulator ({}) uses `{a}`, the robot ({}) `{b}`",
            sim.file.display(),
            robot.file.display()
        ))
    };
    if s.odom_topic != r.odom_topic {
        return Err(differ("ros.odom_topic", &s.odom_topic, &r.odom_topic));
    }
    if s.cmd_vel_topic != r.cmd_vel_topic {
        return Err(differ(
            "ros.cmd_vel_topic",
            &s.cmd_vel_topic,
            &r.cmd_vel_topic,
        ));
    }
    if s.cmd_vel_kind != r.cmd_vel_kind {
        return Err(differ(
            "ros.cmd_vel_kind",
            &format!("{:?}", s.cmd_vel_kind),
            &format!("{:?}", r.cmd_vel_kind),
        ));
    }
    let sim_cams: Vec<Option<&String>> = sim
        .config
        .cameras
        .iter()
        .map(|c| c.image_topic.as_ref())
        .collect();
    let robot_cams: Vec<Option<&String>> = r.cameras.iter().map(|c| Some(&c.image_topic)).collect();
    if sim_cams != robot_cams {
        return Err(differ(
            "cameras[].image_topic",
            &format!("{sim_cams:?}"),
            &format!("{robot_cams:?}"),
        ));
    }
    Ok(())
}

/// `p` as an absolute path (against the current directory), so a config written elsewhere
/// still finds it.
fn absolute(p: &Path) -> Result<PathBuf, HilRunError> {
    std::path::absolute(p).map_err(|source| HilRunError::Io {
        path: p.to_path_buf(),
        source,
    })
}

/// The simulator's launch config for one run: the run's seed and presence, DDS on 127.0.0.1
/// in the run's domain. Its file paths (map, calibrations) are absolute, so the file works
/// from any directory.
pub fn simulator_config(run: &HilRun<'_>) -> Result<Launch, HilRunError> {
    let mut sim = run
        .sim
        .clone()
        .with_overrides(&RunOptions {
            seed: Some(run.seed),
            present_ids: Some(run.present_ids.clone()),
            ..RunOptions::default()
        })
        .map_err(RuntimeError::from)?;
    let c = &mut sim.config;
    c.run.log = None;
    c.map = absolute(&c.map)?;
    for cam in &mut c.cameras {
        if let Some(cal) = &cam.calibration {
            cam.calibration = Some(absolute(cal)?);
        }
        if cam.live_intrinsics {
            // Read back as the live CameraInfo, as the trial's config said.
            cam.calibration = Some(PathBuf::from(crate::runtime::config::LIVE_CALIBRATION));
        }
    }
    let ros = c.ros.get_or_insert_with(Default::default);
    // A ROS robot's camera topics are derived from `cameras[i]` at load (a robot's own
    // launch played by a driver profile): the file gives them per camera only.
    ros.cameras.clear();
    ros.domain_id = Some(run.domain_id);
    ros.networks = vec![Ipv4Addr::LOCALHOST];
    Ok(sim)
}

/// The robot side of one run: the run's domain, DDS on 127.0.0.1, the simulator's true pose
/// subscribed (for the log).
pub fn robot_launch(robot: &Launch, domain_id: u16) -> Launch {
    let mut robot = robot.clone();
    if let Some(ros) = robot.config.ros.as_mut() {
        ros.domain_id = Some(domain_id);
        ros.networks = vec![Ipv4Addr::LOCALHOST];
        ros.ground_truth_topic
            .get_or_insert_with(|| GROUND_TRUTH_TOPIC.to_string());
    }
    robot
}

/// A child simulator: stopped (stdin closed, then killed after a timeout) when dropped, so an
/// error or a cancelled trial never leaves one running.
struct Simulator {
    child: Option<Child>,
}

impl Simulator {
    /// Closes its stdin (it stops by itself) and waits for it, at most
    /// [`SIMULATOR_STOP_TIMEOUT_S`]; then kills it.
    async fn stop(&mut self) -> Option<std::process::ExitStatus> {
        let mut child = self.child.take()?;
        drop(child.stdin.take());
        let deadline =
            tokio::time::Instant::now() + Duration::from_secs_f64(SIMULATOR_STOP_TIMEOUT_S);
        loop {
            match child.try_wait() {
                Ok(Some(status)) => return Some(status),
                Ok(None) if tokio::time::Instant::now() < deadline => {
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
                _ => {
                    tracing::warn!("the simulator did not stop in time: killing it");
                    let _ = child.kill();
                    return child.wait().ok();
                }
            }
        }
    }
}

impl Drop for Simulator {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn create(path: &Path) -> Result<std::fs::File, HilRunError> {
    std::fs::File::create(path).map_err(|source| HilRunError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Runs one HIL run: starts the simulator, runs the robot side until it ends (or `cancel`,
/// or the simulator exits first), then stops the simulator. Call inside a multi-threaded
/// tokio runtime, in a private network namespace.
pub async fn run_hil(
    sides: &HilSides,
    run: &HilRun<'_>,
    cancel: watch::Receiver<bool>,
) -> Result<RunSummary, HilRunError> {
    let sim = simulator_config(run)?;
    let stem = run.work_dir.join(format!("{}-sim", run.run_id));
    let config_path = stem.with_extension("yaml");
    let yaml = serde_saphyr::to_string(&sim.config).map_err(|e| HilRunError::Yaml {
        path: config_path.clone(),
        message: e.to_string(),
    })?;
    let profile_args: Vec<&str> = match sides.profile {
        Some(p) => vec!["--profile", p.name()],
        None => Vec::new(),
    };
    let header = format!(
        "# The simulator of HIL run {} (written by `brule trial --hil` from {}).\n\
         # Repeat by hand: brule simulate {}{}\n",
        run.run_id,
        run.sim.file.display(),
        profile_args
            .iter()
            .map(|a| format!("{a} "))
            .collect::<String>(),
        config_path.display()
    );
    std::fs::write(&config_path, header + &yaml).map_err(|source| HilRunError::Io {
        path: config_path.clone(),
        source,
    })?;
    let stderr_path = stem.with_extension("stderr");
    let child = Command::new(&sides.exe)
        .arg("simulate")
        .arg(&config_path)
        .args(&profile_args)
        .arg("--stop-on-stdin-eof")
        .env("RUST_LOG", "info,rustdds=off,ros2_client=warn")
        .stdin(Stdio::piped())
        .stdout(create(&stem.with_extension("stdout"))?)
        .stderr(create(&stderr_path)?)
        .spawn()
        .map_err(|source| HilRunError::Spawn {
            exe: sides.exe.clone(),
            source,
        })?;
    let mut simulator = Simulator { child: Some(child) };

    // The robot side stops on the trial's cancel and when the simulator exits first.
    let (stop_tx, stop_rx) = watch::channel(false);
    let robot = robot_launch(&sides.robot, run.domain_id);
    let options = RunOptions {
        planner: Some(run.planner),
        seed: Some(run.seed),
        log: Some(run.log.clone()),
        realtime: None,
        present_ids: Some(run.present_ids.clone()),
        masked_ids: Some(run.masked_ids.clone()),
        run_id: Some(run.run_id.to_string()),
        patrol_until_s: None,
        vitals_csv: None,
    };
    let robot_run = run_launch(robot, options, stop_rx, false);
    tokio::pin!(robot_run);
    let mut cancel = cancel;
    let mut watching_cancel = true;
    let mut early_exit: Option<String> = None;
    let mut poll = tokio::time::interval(Duration::from_millis(100));
    let summary = loop {
        tokio::select! {
            s = &mut robot_run => break s,
            changed = cancel.changed(), if watching_cancel => {
                // A dropped sender cannot cancel any more: stop watching it.
                watching_cancel = changed.is_ok();
                if *cancel.borrow() {
                    let _ = stop_tx.send(true);
                }
            }
            _ = poll.tick(), if early_exit.is_none() => {
                if let Some(child) = simulator.child.as_mut()
                    && let Ok(Some(status)) = child.try_wait()
                {
                    early_exit = Some(status.to_string());
                    let _ = stop_tx.send(true);
                }
            }
        }
    };
    simulator.stop().await;
    if let Some(status) = early_exit {
        return Err(HilRunError::SimulatorExited {
            run_id: run.run_id.to_string(),
            status,
            stderr: stderr_path,
        });
    }
    Ok(summary?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> Launch {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("launch-configs")
            .join(name);
        Launch::load(&path).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn consecutive_runs_get_distinct_domains_inside_the_usual_range() {
        assert_eq!(domain_of_run(0), FIRST_DOMAIN_ID);
        for k in 0..1000 {
            assert_ne!(domain_of_run(k), domain_of_run(k + 1));
            assert!((FIRST_DOMAIN_ID..FIRST_DOMAIN_ID + DOMAIN_COUNT).contains(&domain_of_run(k)));
            assert!(domain_of_run(k) <= 232);
        }
    }

    /// The per-run simulator config is a launch config `brule simulate` loads back, with the
    /// run's seed, presence, domain and loopback-only DDS.
    #[test]
    fn the_simulator_config_round_trips_with_the_runs_settings() {
        let sim = shipped("hil-sim.yaml");
        let dir = tempfile::tempdir().unwrap();
        let run = HilRun {
            sim: &sim,
            run_id: "brule-present206-r1",
            planner: PlannerKind::Brule,
            seed: 12,
            present_ids: vec![206, 202],
            masked_ids: vec![209],
            log: dir.path().join("x.mcap"),
            work_dir: dir.path(),
            domain_id: 42,
        };
        let cfg = simulator_config(&run).unwrap();
        let path = dir.path().join("sim.yaml");
        std::fs::write(&path, serde_saphyr::to_string(&cfg.config).unwrap()).unwrap();
        let back = Launch::load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back.config, cfg.config);
        let ros = back.config.ros.unwrap();
        assert_eq!(ros.domain_id, Some(42));
        assert_eq!(ros.networks, vec![Ipv4Addr::LOCALHOST]);
        assert_eq!(back.config.run.seed, 12);
        assert_eq!(
            back.config.sim.unwrap().presence,
            crate::runtime::config::PresenceSpec::Given {
                present_ids: vec![206, 202]
            }
        );
    }

    #[test]
    fn the_robot_side_subscribes_the_truth_on_loopback_in_the_runs_domain() {
        let r = robot_launch(&shipped("hil-robot.yaml"), 17);
        let ros = r.config.ros.unwrap();
        assert_eq!(ros.domain_id, Some(17));
        assert_eq!(ros.networks, vec![Ipv4Addr::LOCALHOST]);
        assert_eq!(ros.ground_truth_topic.as_deref(), Some(GROUND_TRUTH_TOPIC));
    }

    #[test]
    fn the_shipped_pair_matches_and_a_mismatch_names_the_key() {
        let sim = shipped("hil-sim.yaml");
        let robot = shipped("hil-robot.yaml");
        check_sides_match(&sim, &robot).unwrap();
        let mut other = robot.clone();
        if let Some(ros) = other.config.ros.as_mut() {
            ros.odom_topic = "/elsewhere".into();
        }
        let e = check_sides_match(&sim, &other).unwrap_err().to_string();
        assert!(
            e.contains("ros.odom_topic") && e.contains("/elsewhere"),
            "{e}"
        );
    }
}
