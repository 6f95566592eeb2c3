//! Replanning on observed presence, end to end on the simulated robot (`brule run` as a
//! library call): maps/two-routes.yaml, where one of the mutex tags 301 (north route) and 302
//! (south route) is on the wall. BRULE's first plan takes the north route; with only 302
//! there, the robot must declare 301 absent from frames that should have seen it, replan
//! with the LEPD conditioned on that, and turn to the south route, reaching the goal. With
//! replanning off it drives the north route to the end. Seeded runs repeat bit for bit.

// Test harness: a failed unwrap/expect here is a failed test, not a panic on input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use brule::runtime::{Launch, RunEventKind, RunOptions, RunSummary, run_launch};
use tokio::sync::watch;

/// Roadmap nodes of maps/two-routes.yaml: the middle of the north and the south route.
const NORTH: usize = 2;
const SOUTH: usize = 5;

fn launch(replan: bool) -> Launch {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("launch-configs/sim-two-routes.yaml");
    let mut l = Launch::load(&file).unwrap_or_else(|e| panic!("{e}"));
    l.config.planner.replan_on_observation = replan;
    l
}

fn run(replan: bool, seed: u64) -> RunSummary {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (_tx, cancel) = watch::channel(false);
    let options = RunOptions {
        realtime: Some(false),
        seed: Some(seed),
        ..Default::default()
    };
    rt.block_on(run_launch(launch(replan), options, cancel, false))
        .unwrap_or_else(|e| panic!("{e}"))
}

fn messages(s: &RunSummary, kind: RunEventKind) -> Vec<String> {
    s.events
        .iter()
        .filter(|e| e.kind == kind)
        .map(|e| e.message.clone())
        .collect()
}

#[test]
fn finding_the_north_tag_absent_the_robot_replans_to_the_south_route() {
    let on = run(true, 1);
    println!("{on}");
    assert!(on.reached, "{on}");
    // The first plan is the north route: the tag on it is the absent one.
    assert!(on.plan_nodes.contains(&NORTH), "{:?}", on.plan_nodes);
    assert!(!on.plan_nodes.contains(&SOUTH), "{:?}", on.plan_nodes);
    let presence = messages(&on, RunEventKind::Presence);
    assert!(
        presence
            .iter()
            .any(|m| m.contains("tag 301 declared absent")),
        "{presence:?}"
    );
    assert!(
        !presence.iter().any(|m| m.contains("declared present")),
        "{presence:?}"
    );
    let replans = messages(&on, RunEventKind::Replan);
    assert!(
        replans
            .iter()
            .any(|m| m.contains("adopted") && m.contains("turns toward")),
        "{replans:?}"
    );
    assert_eq!(on.counts.presence_declarations, 1);
    assert!(on.counts.replans_requested >= 1 && on.counts.replans_adopted >= 1);
    assert_eq!(on.counts.replans_failed, 0);
    let last = on.replan_nodes.last().expect("a replan switched to");
    assert!(last.contains(&SOUTH), "{last:?}");
    // It went there, and the tag there was seen: the south route, then the goal.
    assert!(on.nodes_reached.contains(&SOUTH), "{:?}", on.nodes_reached);
    assert!(!on.nodes_reached.contains(&NORTH), "{:?}", on.nodes_reached);
    assert!(on.to_string().contains("presence: 1 declared"), "{on}");

    let off = run(false, 1);
    println!("{off}");
    assert!(off.reached, "{off}");
    assert_eq!(off.plan_nodes, on.plan_nodes, "the same first plan");
    assert!(
        off.nodes_reached.contains(&NORTH),
        "{:?}",
        off.nodes_reached
    );
    assert!(
        !off.nodes_reached.contains(&SOUTH),
        "{:?}",
        off.nodes_reached
    );
    assert!(messages(&off, RunEventKind::Presence).is_empty());
    assert!(messages(&off, RunEventKind::Replan).is_empty());
    assert_eq!(off.counts.replans_requested, 0);
    assert!(!off.to_string().contains("presence:"), "{off}");
}

#[test]
fn a_seeded_replanning_run_repeats_bit_for_bit() {
    let (a, b) = (run(true, 4), run(true, 4));
    assert!(a.counts.replans_adopted >= 1, "{a}");
    assert_eq!(a.commands, b.commands, "every command");
    assert_eq!(a.final_estimate, b.final_estimate);
    assert_eq!(
        a.truth.as_ref().map(|t| t.world_from_robot),
        b.truth.as_ref().map(|t| t.world_from_robot)
    );
    assert_eq!(a.replan_nodes, b.replan_nodes);
    let stamps = |s: &RunSummary| -> Vec<(i64, String)> {
        s.events
            .iter()
            .filter(|e| matches!(e.kind, RunEventKind::Presence | RunEventKind::Replan))
            .map(|e| (e.stamp.nanos, e.message.clone()))
            .collect()
    };
    assert_eq!(stamps(&a), stamps(&b));
}

/// A replan that fails leaves the current plan in force: the run says so, counts it, and the
/// robot drives the north route to the goal as if it had not replanned.
#[test]
fn a_failed_replan_keeps_the_current_plan() {
    use brule::map::Map;
    use brule::runtime::{
        NoObserver, PlanError, RobotRun, RobotSource, estimator_setup, planner_fn, run_robot,
        start_pose,
    };
    let launch = launch(true);
    let map = Map::load(&launch.config.map).unwrap();
    let mut plan = planner_fn(&launch, &map, launch.config.planner.kind).unwrap();
    let start = start_pose(&launch, &map).unwrap();
    let config = estimator_setup::estimator_config(&launch);
    let prior = estimator_setup::prior_map(&launch, &map, start);
    let estimator = Box::new(estimator_setup::build_estimator(&launch, config, &prior).unwrap());
    let run = RobotRun {
        robot: RobotSource::Simulated {
            present: vec![300, 302, 303],
            plan: Box::new(move |r| {
                if r.is_replan() {
                    Err(PlanError::Unavailable)
                } else {
                    plan(r)
                }
            }),
        },
        estimator,
        options: RunOptions {
            realtime: Some(false),
            seed: Some(1),
            ..Default::default()
        },
        observer: Box::new(NoObserver),
        launch,
        map,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (_tx, cancel) = watch::channel(false);
    let s = rt.block_on(run_robot(run, cancel)).unwrap();
    assert!(s.reached, "{s}");
    assert_eq!(s.counts.presence_declarations, 1);
    assert_eq!(
        (s.counts.replans_requested, s.counts.replans_failed),
        (1, 1)
    );
    assert_eq!(s.counts.replans_adopted, 0);
    let replans = messages(&s, RunEventKind::Replan);
    assert!(
        replans
            .iter()
            .any(|m| m.contains("planning failed") && m.contains("following the current plan")),
        "{replans:?}"
    );
    assert!(s.nodes_reached.contains(&NORTH) && !s.nodes_reached.contains(&SOUTH));
}

/// Post-run analysis of a run that switched routes measures cross-track against the path the
/// robot was commanded to follow (the north route up to the switch, then the south route), not
/// the first plan alone, and says how many plans the run followed.
#[test]
fn the_analysis_of_a_replanned_run_follows_every_plan() {
    use brule::analysis::pipeline::analyze_logs;
    use brule::analysis::reestimate::reestimate;
    use brule::analysis::{AnalysisOptions, analyze_run};
    use brule::runlog::read_run_log;

    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("replan.mcap");
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (_tx, cancel) = watch::channel(false);
    let options = RunOptions {
        realtime: Some(false),
        seed: Some(1),
        log: Some(log.clone()),
        ..Default::default()
    };
    let s = rt
        .block_on(run_launch(launch(true), options, cancel, false))
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(s.reached && s.counts.replans_adopted >= 1, "{s}");

    let options = AnalysisOptions::default();
    let analysis = analyze_logs(std::slice::from_ref(&log), &options, &mut |_| {});
    assert!(analysis.failures.is_empty(), "{:?}", analysis.failures);
    let new = &analysis.runs[0];
    let want = 1 + s.counts.replans_adopted as usize;
    assert_eq!(new.plans_followed, want);
    assert_eq!(new.followed_plans.len(), want);
    assert!(new.followed_plans[1].node_ids.contains(&SOUTH));
    assert!(new.followed_plans[1].adopted_s > 0.0);

    // Today's analysis of the same log, the first plan only (the switches left out).
    let mut first_only = read_run_log(&log).unwrap();
    assert!(!first_only.replan_notes.is_empty());
    first_only.replan_notes.clear();
    let reference = reestimate(&first_only, options.smooth).unwrap();
    let old = analyze_run(&first_only, reference, &options).unwrap();
    assert_eq!(old.plans_followed, 1);
    println!(
        "cross-track max abs / RMSE: first plan only {:.3} / {:.3} m, followed path {:.3} / {:.3} m",
        old.cross_track.max_abs,
        old.cross_track.rmse,
        new.cross_track.max_abs,
        new.cross_track.rmse
    );
    assert!(old.cross_track.max_abs > 2.0, "{:?}", old.cross_track);
    assert!(new.cross_track.max_abs < 1.0, "{:?}", new.cross_track);

    let out = dir.path().join("analysis");
    analysis.write(&out).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis.json")).unwrap()).unwrap();
    assert_eq!(json["runs"][0]["plans_followed"], want);
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("| plans followed |"), "{summary}");
}
