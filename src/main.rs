//! The `brule` command line: parsing and wiring only; the work lives in the library
//! (`brule::cli::*` holds one file per subcommand).

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "brule",
    version,
    about = "Belief-roadmap planning under landmark evanescence, and the robot stack around it"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plan a path on a map with BRULE, BRULE-E or the optimistic BRM.
    Plan(brule::cli::plan::Args),
    /// Detect AprilTags in images and report pose, range and bearing.
    Detect(brule::cli::detect::Args),
    /// Run the robot stack (simulated robot or ROS 2) from a launch config.
    Run(brule::cli::run::Args),
    /// The paper's real-world trial on the simulated robot: run each planner several times, then analyse.
    Trial(brule::cli::trial::Args),
    /// The simulated robot of a launch config as a ROS 2 node (hardware-in-the-loop).
    Simulate(brule::cli::simulate::Args),
    /// An hour (or --duration-s) of patrolling over DDS, sampling the robot process's vitals.
    Soak(brule::cli::soak::Args),
    /// Analyse run logs: offline re-estimate, cross-track error, goal error, plots.
    Analyze(brule::cli::analyze::Args),
    /// Fit the robot model's noise (odometry, range/bearing) to run logs by maximum likelihood.
    Calibrate(brule::cli::calibrate::Args),
    /// The paper's simulation experiments: generate, run, merge, report.
    #[command(subcommand)]
    Experiment(brule::cli::experiment::Command),
    /// Run log tools: `recover` an unfinished log into a valid, indexed one.
    #[command(subcommand)]
    Log(brule::cli::log::Command),
}

fn main() -> std::process::ExitCode {
    brule::cli::init_tracing();
    // Negative numbers are values on every subcommand (`--start-heading-rad -0.5`).
    let matches = brule::cli::allow_negative_numbers(Cli::command()).get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let result = match cli.command {
        Command::Plan(a) => brule::cli::plan::run(a),
        Command::Detect(a) => brule::cli::detect::run(a),
        Command::Run(a) => brule::cli::run::run(a),
        Command::Trial(a) => brule::cli::trial::run(a),
        Command::Simulate(a) => brule::cli::simulate::run(a),
        Command::Soak(a) => brule::cli::soak::run(a),
        Command::Analyze(a) => brule::cli::analyze::run(a),
        Command::Calibrate(a) => brule::cli::calibrate::run(a),
        Command::Experiment(c) => brule::cli::experiment::run(c),
        Command::Log(c) => brule::cli::log::run(c),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", brule::cli::error_text(&e));
            std::process::ExitCode::FAILURE
        }
    }
}
