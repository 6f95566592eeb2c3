//! The built-in simulated robot (`robot.kind: sim`) as a [`ConnectedRobot`]: its world from the
//! launch's map and the run's present tags, its cameras, odometry and base, and the simulation
//! task that moves it. The run's cancel also fires when the simulation ends on its own
//! (`sim.physics.max_duration_s`): a simulated clock that no longer advances would otherwise
//! leave the executor waiting for its next tick forever.
use std::sync::Arc;

use tokio::sync::watch;
use tokio::task::JoinHandle;

use super::connected::ConnectedRobot;
use super::summary::{RobotFinish, SimulatedTruth};
use super::{
    Launch, PipelineOutcome, PlanFn, RobotIo, RunObserver, RuntimeError, build_world, camera_cones,
    detectors, logging, start_pose,
};
use crate::config::ConfigError;
use crate::execution::ExecState;
use crate::map::Map;
use crate::sensors::sim::{SimBase, SimCameraSpec, SimParts, SimRobot, Truth, TruthHandle};
use crate::sensors::{Camera, Clock, NoTelemetry};
use crate::types::Stamp;

/// Builds the simulated robot of `launch` (a world holding the `present` tags) and starts its
/// simulation; `observer` gets the robot's true pose beside every estimate. Returns the robot
/// for the pipeline, and what ends its simulation.
pub fn connect(
    launch: Launch,
    map: &Map,
    present: Vec<u32>,
    plan: PlanFn,
    observer: Box<dyn RunObserver>,
    cancel: watch::Receiver<bool>,
) -> Result<(ConnectedRobot, SimEnding), RuntimeError> {
    let c = &launch.config;
    let Some(sim) = &c.sim else {
        return Err(ConfigError::invalid(&launch.file, "sim", "missing").into());
    };
    if let Some(t) = c.run.patrol_until_s
        && t >= sim.physics.max_duration_s
    {
        return Err(ConfigError::invalid(
            &launch.file,
            "run.patrol_until_s",
            format!(
                "{t} s is not shorter than sim.physics.max_duration_s ({} s), which ends the \
                 simulation: raise that, or patrol for less",
                sim.physics.max_duration_s
            ),
        )
        .into());
    }
    let start = start_pose(&launch, map)?;
    let world = build_world(&launch, map, &|id| present.contains(&id));
    let cams: Vec<SimCameraSpec> = c
        .cameras
        .iter()
        .zip(camera_cones(&launch))
        .map(|(cam, cone)| SimCameraSpec {
            name: cam.name.clone(),
            rate_hz: cam.rate_hz,
            cone,
        })
        .collect();
    let (renderer, sim_detectors) = detectors::sim_perception(&launch, &world)?;
    let (seed, realtime) = (c.run.seed, c.run.realtime);
    let max_duration_s = sim.physics.max_duration_s;
    let SimParts {
        robot,
        cameras,
        odometry,
        base,
        oracle,
        truth,
        clock,
    } = SimRobot::build(
        sim.params(map.landmarks().iter().map(|l| l.id).collect()),
        world,
        cams,
        renderer,
        start,
        Stamp::default(),
        seed,
    );
    let detectors = sim_detectors.build(&launch, &oracle, cameras.len());
    let clock: Arc<dyn Clock> = Arc::new(clock);
    let base_view = base.clone();
    let io = RobotIo {
        clock,
        cameras: cameras
            .into_iter()
            .map(|c| Box::new(c) as Box<dyn Camera>)
            .collect(),
        odometry: Box::new(odometry),
        sink: Box::new(base),
        telemetry: Box::new(NoTelemetry),
        gauges: Vec::new(),
        input_health: None,
        ground_truth: None,
    };
    let observer: Box<dyn RunObserver> = Box::new(logging::TruthTap::new(observer, truth.clone()));
    let (stop_tx, stop_rx) = watch::channel(false);
    let (run_cancel_tx, run_cancel_rx) = watch::channel(*cancel.borrow());
    let forward_cancel = {
        let tx = run_cancel_tx.clone();
        let mut cancel = cancel;
        tokio::spawn(async move {
            while cancel.changed().await.is_ok() {
                if *cancel.borrow() {
                    let _ = tx.send(true);
                    break;
                }
            }
        })
    };
    let simulation = tokio::spawn(async move {
        let t = robot.run(realtime, stop_rx).await;
        let _ = run_cancel_tx.send(true);
        t
    });
    let robot = ConnectedRobot {
        launch,
        io,
        detectors,
        plan,
        observer,
        cancel: run_cancel_rx,
    };
    let ending = SimEnding {
        stop: stop_tx,
        forward_cancel,
        simulation,
        truth,
        base: base_view,
        present,
        max_duration_s,
    };
    Ok((robot, ending))
}

/// What ends a simulated run: the simulation to stop, and what it knows of the truth.
pub struct SimEnding {
    stop: watch::Sender<bool>,
    forward_cancel: JoinHandle<()>,
    simulation: JoinHandle<Truth>,
    truth: TruthHandle,
    base: SimBase,
    present: Vec<u32>,
    max_duration_s: f64,
}

impl SimEnding {
    /// Stops the simulation; a run the simulation's time limit ended is aborted (unless it
    /// had reached its goal). Returns the truth and every command the base received.
    pub async fn finish(self, outcome: &mut PipelineOutcome) -> RobotFinish {
        let _ = self.stop.send(true);
        self.forward_cancel.abort();
        let final_truth = self.simulation.await.unwrap_or_else(|_| self.truth.get());
        if final_truth.timed_out && outcome.state != ExecState::Succeeded {
            outcome.state = ExecState::Aborted;
            outcome.failure = Some(format!(
                "the simulation reached its time limit (sim.physics.max_duration_s = {} s){}",
                self.max_duration_s,
                outcome
                    .failure
                    .as_ref()
                    .map(|f| format!("; {f}"))
                    .unwrap_or_default()
            ));
        }
        RobotFinish {
            truth: Some(SimulatedTruth {
                final_pose: final_truth,
                present_tags: self.present,
            }),
            commands: self.base.snapshot().history,
            events: Vec::new(),
        }
    }
}
