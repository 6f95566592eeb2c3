//! brule: planning a robot's path around landmarks that may have vanished (BRULE, Fuentes et
//! al., ICRA), and the robot stack around the planner.
//!
//! Data flows one way:
//!
//! ```text
//! sensors -> perception -> estimation -> planning -> execution -> command sink
//!              (runtime wires them on tokio; runlog records; analysis replays)
//! ```
//!
//! The math modules (`geometry`, `lepd`, `belief`, `planning`) know nothing of time, ROS or
//! images; the same planner serves the robot binary and the paper's experiments.

pub mod analysis;
pub mod belief;
pub mod cli;
pub mod config;
pub mod estimation;
pub mod execution;
pub mod experiments;
pub mod fonts;
pub mod geometry;
pub mod hil;
pub mod lepd;
pub mod map;
pub mod model;
pub mod msgs;
pub mod perception;
pub mod planning;
pub mod ros;
pub mod runlog;
pub mod runtime;
pub mod sensors;
pub mod soak;
pub mod stats;
pub mod trial;
pub mod types;
