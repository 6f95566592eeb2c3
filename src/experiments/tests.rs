//! Runner, shards, merge and report on tiny environments (the stress maps), fast enough for
//! the test suite; the real tiers run from the command line.

use std::path::{Path, PathBuf};

use super::generate::{self, Family, GeneratorOptions};
use super::merge;
use super::run::{self, PlannerSpec, Row, RunConfig, Shard, Tier};

/// A manifest over copies of the shipped stress maps.
pub(crate) fn tiny_envs(dir: &Path) -> PathBuf {
    let envs = dir.join("envs");
    std::fs::create_dir_all(envs.join("env")).unwrap();
    let maps = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps");
    let mut manifest =
        String::from("generator_seed: 0\nsemantic: paper\ncluster_box: centered\nenvironments:\n");
    for (i, (file, family)) in [
        ("mutex-stress.yaml", "mutex"),
        ("independent-stress.yaml", "independent"),
    ]
    .iter()
    .enumerate()
    {
        std::fs::copy(maps.join(file), envs.join("env").join(file)).unwrap();
        manifest.push_str(&format!(
            "  - name: {i:02}-{family}\n    family: {family}\n    map: env/{file}\n    num_landmarks: 2\n    start_goal_seed: {}\n    evaluation_seed: {}\n    params: {{}}\n",
            100 + i,
            200 + i
        ));
    }
    std::fs::write(envs.join("manifest.yaml"), manifest).unwrap();
    envs
}

pub(crate) fn tiny_config(trials: usize) -> RunConfig {
    RunConfig {
        trials_per_env: trials,
        eval_samples: 8,
        planners: run::paper_planners(&[1, 2]),
        plan_timeout_s: 60.0,
        env_filter: vec![],
        max_envs_per_family: None,
        ..RunConfig::tier(Tier::Smoke)
    }
}

fn results(dir: &Path) -> Vec<Row> {
    let mut rows = Vec::new();
    for f in merge::result_files(dir).unwrap() {
        rows.extend(run::read_rows(&f, false).unwrap());
    }
    rows
}

/// Rows without the wall time (which differs between runs), NaN made comparable.
fn timeless(mut rows: Vec<Row>) -> Vec<Row> {
    let unnan = |v: &mut f64| {
        if v.is_nan() {
            *v = f64::MAX;
        }
    };
    for r in &mut rows {
        r.plan_time_s = 0.0;
        for v in [
            &mut r.expected_size,
            &mut r.expected_size_se,
            &mut r.exact_size,
            &mut r.planner_size,
            &mut r.regret,
        ] {
            unnan(v);
        }
    }
    rows
}

#[test]
fn every_planner_and_size_gets_a_row_and_privileged_regret_is_zero() {
    let tmp = tempfile::tempdir().unwrap();
    let envs = tiny_envs(tmp.path());
    let out = tmp.path().join("out");
    let config = tiny_config(2);
    let s = run::run(&envs, &out, config.clone(), Shard::ALL, &run::no_progress).unwrap();
    assert_eq!(s.rows_written, 2 * 2 * config.planners.len());
    let rows = results(&out);
    for env in ["00-mutex", "01-independent"] {
        for trial in 0..2 {
            for p in &config.planners {
                let r = rows
                    .iter()
                    .find(|r| {
                        r.env == env
                            && r.trial == trial
                            && r.planner == p.name()
                            && r.size == p.size()
                    })
                    .unwrap_or_else(|| panic!("no row for {env} {trial} {p:?}"));
                assert_eq!(r.status, "ok", "{r:?}");
                assert_eq!(r.eval_samples, 8);
                assert!(r.expected_size.is_finite() && (0.0..=1.0).contains(&r.expected_size));
                if *p == PlannerSpec::Privileged {
                    assert_eq!(r.regret, 0.0);
                } else {
                    assert!(r.plan.starts_with('S') && r.plan.ends_with('G'), "{r:?}");
                }
            }
        }
    }
    // Trials differ in start and goal, inside the roadmap's bounding box (x = 3 m).
    let starts: Vec<(f64, f64)> = rows.iter().map(|r| (r.start_x_m, r.start_y_m)).collect();
    assert!(
        starts
            .iter()
            .all(|&(x, y)| x == 3.0 && (-3.0..=3.0).contains(&y))
    );
    assert!(starts.iter().any(|s| *s != starts[0]));
    // The report renders every figure and the table.
    let files = super::report::write_report(&rows, &tmp.path().join("report")).unwrap();
    assert_eq!(files.len(), 2 + 2 * 2 + 1);
    let md = std::fs::read_to_string(tmp.path().join("report/report.md")).unwrap();
    assert!(
        md.contains("| mutex | brule | 2 |") && md.contains("| all | privileged | 0 |"),
        "{md}"
    );
}

#[test]
fn shards_merged_equal_the_unsharded_run() {
    let tmp = tempfile::tempdir().unwrap();
    let envs = tiny_envs(tmp.path());
    let config = tiny_config(3);
    let whole = tmp.path().join("whole");
    run::run(&envs, &whole, config.clone(), Shard::ALL, &run::no_progress).unwrap();
    let sharded = tmp.path().join("sharded");
    for i in 0..3 {
        let shard = Shard::parse(&format!("{i}/3")).unwrap();
        run::run(&envs, &sharded, config.clone(), shard, &run::no_progress).unwrap();
    }
    assert_eq!(merge::result_files(&sharded).unwrap().len(), 3);
    let m1 = tmp.path().join("m1");
    let m2 = tmp.path().join("m2");
    let s = merge::merge(&[sharded], &m1).unwrap();
    assert_eq!(s.rows, 2 * 3 * config.planners.len());
    merge::merge(&[whole], &m2).unwrap();
    assert_eq!(timeless(results(&m1)), timeless(results(&m2)));
}

#[test]
fn merge_and_resume_refuse_a_different_configuration() {
    let tmp = tempfile::tempdir().unwrap();
    let envs = tiny_envs(tmp.path());
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    run::run(&envs, &a, tiny_config(1), Shard::ALL, &run::no_progress).unwrap();
    let mut other = tiny_config(1);
    other.eval_samples = 4;
    run::run(&envs, &b, other.clone(), Shard::ALL, &run::no_progress).unwrap();
    let err = merge::merge(&[a.clone(), b], &tmp.path().join("m")).unwrap_err();
    assert!(matches!(err, run::RunError::ConfigMismatch { .. }), "{err}");
    let err = run::run(&envs, &a, other, Shard::ALL, &run::no_progress).unwrap_err();
    assert!(err.to_string().contains("different configuration"), "{err}");
}

#[test]
fn resume_skips_finished_rows_and_repairs_a_torn_line() {
    let tmp = tempfile::tempdir().unwrap();
    let envs = tiny_envs(tmp.path());
    let out = tmp.path().join("out");
    let config = tiny_config(2);
    run::run(&envs, &out, config.clone(), Shard::ALL, &run::no_progress).unwrap();
    let path = out.join("results.csv");
    let full = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = full.lines().collect();
    // Keep the header and 5 rows, then half of the next line (a kill during a write).
    let kept: String = lines[..6].iter().map(|l| format!("{l}\n")).collect();
    let torn = &lines[6][..lines[6].len() / 2];
    std::fs::write(&path, format!("{kept}{torn}")).unwrap();
    let s = run::run(&envs, &out, config.clone(), Shard::ALL, &run::no_progress).unwrap();
    assert_eq!(s.rows_skipped, 5);
    assert_eq!(s.rows_written, 2 * 2 * config.planners.len() - 5);
    let after = std::fs::read_to_string(&path).unwrap();
    assert!(after.starts_with(&kept), "finished rows were rewritten");
    let rows = run::read_rows(&path, false).unwrap();
    let keys: std::collections::BTreeSet<_> = rows.iter().map(Row::key).collect();
    assert_eq!(keys.len(), rows.len());
    assert_eq!(rows.len(), 2 * 2 * config.planners.len());
    // Nothing left to do.
    let s = run::run(&envs, &out, config, Shard::ALL, &run::no_progress).unwrap();
    assert_eq!(s.rows_written, 0);
}

#[test]
fn smoke_tier_has_every_planner_and_size_and_one_environment_per_family() {
    let c = RunConfig::tier(Tier::Smoke);
    for k in run::PAPER_SIZES {
        assert!(c.planners.contains(&PlannerSpec::Brule(k)));
        assert!(c.planners.contains(&PlannerSpec::BruleE(k)));
    }
    assert!(c.planners.contains(&PlannerSpec::Optimistic));
    assert!(c.planners.contains(&PlannerSpec::Privileged));
    let tmp = tempfile::tempdir().unwrap();
    let opts = GeneratorOptions::paper(5);
    generate::write(tmp.path(), &opts, &generate::generate(&opts)).unwrap();
    let (envs, _) = run::load_envs(tmp.path(), &c).unwrap();
    let families: Vec<Family> = envs.iter().map(|e| e.entry.family).collect();
    assert_eq!(
        families,
        [
            Family::Independent,
            Family::Mutex,
            Family::Semantic,
            Family::Spatial
        ]
    );
    assert!(envs.iter().all(|e| e.configs.len() == c.eval_samples));
    let paper = RunConfig::tier(Tier::Paper);
    assert_eq!((paper.trials_per_env, paper.eval_samples), (200, 1000));
    let (all, _) = run::load_envs(
        tmp.path(),
        &RunConfig {
            eval_samples: 1,
            ..paper
        },
    )
    .unwrap();
    assert_eq!(all.len() * 200, 13_200);
}

#[test]
fn shard_specs_parse() {
    assert_eq!(Shard::parse("2/5").unwrap(), Shard { index: 2, count: 5 });
    assert!(Shard::parse("5/5").is_err());
    assert!(Shard::parse("1").is_err());
    assert!(Shard::parse("0/0").is_err());
    assert_eq!(Shard::ALL.file_name(), "results.csv");
    assert_eq!(
        Shard::parse("3/10").unwrap().file_name(),
        "results-shard-3-of-10.csv"
    );
}

#[test]
fn a_timeout_too_large_for_a_duration_means_no_limit() {
    let tmp = tempfile::tempdir().unwrap();
    let envs = tiny_envs(tmp.path());
    let out = tmp.path().join("out");
    let config = RunConfig {
        plan_timeout_s: 1e30,
        planners: run::paper_planners(&[1]),
        ..tiny_config(1)
    };
    let s = run::run(&envs, &out, config.clone(), Shard::ALL, &run::no_progress).unwrap();
    assert_eq!(s.rows_written, 2 * config.planners.len());
    assert!(
        results(&out)
            .iter()
            .all(|r| r.status == "ok" && !r.timed_out)
    );
}

#[test]
fn merge_of_an_incomplete_run_fails_naming_the_missing_units() {
    let tmp = tempfile::tempdir().unwrap();
    let envs = tiny_envs(tmp.path());
    let config = tiny_config(3);
    let sharded = tmp.path().join("sharded");
    // Shards 0 and 1 of 3: shard 2's units are missing (an array too small for N).
    for i in 0..2 {
        let shard = Shard::parse(&format!("{i}/3")).unwrap();
        run::run(&envs, &sharded, config.clone(), shard, &run::no_progress).unwrap();
    }
    let err = merge::merge(std::slice::from_ref(&sharded), &tmp.path().join("m")).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, run::RunError::Incomplete { .. }), "{text}");
    // Units are (environment, trial) in manifest order: shard 2 of 3 has unit 2 (00-mutex
    // trial 2) and unit 5 (01-independent trial 2).
    let per_unit = config.planners.len();
    assert!(
        text.contains(&format!("{} of {} rows", 4 * per_unit, 6 * per_unit)),
        "{text}"
    );
    assert!(text.contains("00-mutex trial 2 optimistic 1"), "{text}");
    assert!(!tmp.path().join("m/results.csv").exists());
    // The last shard completes it.
    run::run(
        &envs,
        &sharded,
        config,
        Shard::parse("2/3").unwrap(),
        &run::no_progress,
    )
    .unwrap();
    merge::merge(&[sharded], &tmp.path().join("m")).unwrap();
}

#[test]
fn tasks_starting_together_never_see_a_partial_run_json() {
    let tmp = tempfile::tempdir().unwrap();
    for round in 0..20 {
        let dir = tmp.path().join(format!("r{round}"));
        std::fs::create_dir_all(&dir).unwrap();
        let config = tiny_config(1);
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..6)
                .map(|_| s.spawn(|| run::check_or_write_config(&dir, &config)))
                .collect();
            for h in handles {
                h.join().unwrap().unwrap();
            }
        });
        let text = std::fs::read_to_string(dir.join(run::RUN_CONFIG_FILE)).unwrap();
        let back: RunConfig = serde_json::from_str(&text).unwrap();
        assert_eq!(back, config);
        // no temporary files left behind
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    }
}

#[test]
fn resumed_evaluations_equal_uninterrupted_ones_value_for_value() {
    // Resume from every cut point of a run: each resumed file equals the uninterrupted one in
    // every column but the wall time (a plan's evaluation does not depend on which plans the
    // per-trial evaluator saw before).
    let tmp = tempfile::tempdir().unwrap();
    let envs = tiny_envs(tmp.path());
    let config = tiny_config(2);
    let whole = tmp.path().join("whole");
    run::run(&envs, &whole, config.clone(), Shard::ALL, &run::no_progress).unwrap();
    let reference = timeless(run::read_rows(&whole.join("results.csv"), false).unwrap());
    let text = std::fs::read_to_string(whole.join("results.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    for cut in [2, 4, 7, 9] {
        let out = tmp.path().join(format!("cut{cut}"));
        std::fs::create_dir_all(&out).unwrap();
        std::fs::copy(
            whole.join(run::RUN_CONFIG_FILE),
            out.join(run::RUN_CONFIG_FILE),
        )
        .unwrap();
        let kept: String = lines[..cut].iter().map(|l| format!("{l}\n")).collect();
        std::fs::write(out.join("results.csv"), kept).unwrap();
        run::run(&envs, &out, config.clone(), Shard::ALL, &run::no_progress).unwrap();
        let mut got = timeless(run::read_rows(&out.join("results.csv"), false).unwrap());
        let mut want = reference.clone();
        got.sort_by_key(Row::key);
        want.sort_by_key(Row::key);
        assert_eq!(got, want, "resumed after {} rows", cut - 1);
    }
}
