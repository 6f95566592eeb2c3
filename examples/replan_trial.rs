//! Replanning on observed presence against plan-once, paired: the same `brule trial` (the
//! library's `trial::run_trial`: same planners, runs, noise seeds and presence
//! configurations) run twice on one launch config, with `planner.replan_on_observation`
//! off and on, and one markdown table of what differs: true goal error, path driven, run
//! time (simulated), declarations and replans, per planner and presence configuration.
//!
//!     cargo run --release --example replan_trial -- CONFIG [RUNS] [DRIFT_SCALE] [OUT] [ABSENCE]
//!
//! CONFIG: a simulated launch (launch-configs/sim-killian.yaml, sim-two-routes.yaml, ...).
//! RUNS per planner (default 6), DRIFT_SCALE the trial's `--odometry-drift-scale` (default 1),
//! OUT the directory for both trials' logs (default out/replan-trial), ABSENCE `ignore-list`
//! (default) or `physical`. Figures in EXPERIMENTS.md come from this.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use brule::analysis::AnalysisOptions;
use brule::runtime::{Launch, PlannerKind};
use brule::trial::{AbsenceMode, TrialSpec, run_trial};

fn mean_std(v: &[f64]) -> String {
    if v.is_empty() {
        return "n/a".into();
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    format!("{m:.1} ± {:.1}", var.sqrt())
}

/// Per (planner, configuration): true goal error cm, path m, time s, replans adopted,
/// declarations, goals reached.
type Rows = BTreeMap<(String, String), (Vec<f64>, Vec<f64>, Vec<f64>, u64, u64, usize)>;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(config) = args.first() else {
        eprintln!("usage: replan_trial CONFIG [RUNS] [DRIFT_SCALE] [OUT] [ABSENCE]");
        return ExitCode::from(2);
    };
    let runs: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(6);
    let drift: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let out = PathBuf::from(args.get(3).map_or("out/replan-trial", String::as_str));
    let absence = match args.get(4).map(String::as_str) {
        Some("physical") => AbsenceMode::Physical,
        _ => AbsenceMode::IgnoreList,
    };
    let base = match Launch::load(&PathBuf::from(config)) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let mut table: BTreeMap<bool, Rows> = BTreeMap::new();
    for replan in [false, true] {
        let mut launch = base.clone();
        launch.config.planner.replan_on_observation = replan;
        let spec = TrialSpec {
            planners: vec![PlannerKind::Brule, PlannerKind::BruleE],
            runs,
            seed: 0,
            absence,
            out: out.join(if replan { "replan" } else { "plan-once" }),
            analysis: AnalysisOptions::default(),
            odometry_drift_scale: drift,
            hil: None,
        };
        let wall = std::time::Instant::now();
        let (_tx, cancel) = tokio::sync::watch::channel(false);
        let outcome = match rt.block_on(run_trial(&launch, &spec, cancel, &mut |_| {})) {
            Ok(o) => o,
            Err(e) => {
                eprintln!("{e}");
                return ExitCode::FAILURE;
            }
        };
        eprintln!(
            "replan {replan}: {} runs in {:.1} s wall",
            outcome.runs.len(),
            wall.elapsed().as_secs_f64()
        );
        let rows = table.entry(replan).or_default();
        for r in &outcome.runs {
            let s = &r.summary;
            let e = rows
                .entry((r.planner.name().to_string(), r.configuration.label.clone()))
                .or_default();
            e.0.push(100.0 * s.final_error_true_m.unwrap_or(f64::NAN));
            e.1.push(s.truth.as_ref().map_or(f64::NAN, |t| t.distance_m));
            e.2.push(s.run_time_s);
            e.3 += s.counts.replans_adopted;
            e.4 += s.counts.presence_declarations;
            e.5 += usize::from(s.reached);
        }
    }
    println!(
        "| planner | presence | replanning | true goal error (cm) | path driven (m) | time (s) | \
         declarations | replans switched to | reached |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let empty = Rows::new();
    let keys: Vec<(String, String)> = table
        .get(&false)
        .unwrap_or(&empty)
        .keys()
        .cloned()
        .collect();
    for key in keys {
        for replan in [false, true] {
            if let Some((err, path, time, replans, decl, reached)) =
                table.get(&replan).and_then(|t| t.get(&key))
            {
                println!(
                    "| {} | {} | {} | {} | {} | {} | {decl} | {replans} | {reached}/{} |",
                    key.0,
                    key.1,
                    if replan { "on" } else { "off" },
                    mean_std(err),
                    mean_std(path),
                    mean_std(time),
                    err.len()
                );
            }
        }
    }
    ExitCode::SUCCESS
}
