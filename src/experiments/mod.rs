//! The paper's simulation experiments: environment generation, trial runs, merging
//! of shards and the report.
//!
//! What flows in: a seed (generation), then the generated environment directory. What flows
//! out: map files + a manifest (`generate`), one CSV row per (trial, planner) (`run`), and the
//! figures and tables of the report. Uses `map` and `planning` only; nothing here knows of
//! ROS, images or the robot stack, except [`replan`], the replanning experiment, which runs
//! the simulated robot (`runtime`) with replanning off and on.

pub mod error;
pub mod generate;
pub mod merge;
pub mod replan;
pub mod report;
pub mod rows;
pub mod run;
#[cfg(test)]
mod tests;
