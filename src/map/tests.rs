use super::*;

const BASE: &str = r#"
name: small
description: "a test map"
landmarks:
  - {id: 10, x_m: 0.0, y_m: 1.0}
  - {id: 11, x_m: 1.0, y_m: 1.0, position_std_m: 0.1}
  - {id: 12, x_m: 2.0, y_m: 1.0}
  - {id: 13, x_m: 3.0, y_m: 1.0}
  - {id: 14, x_m: 4.0, y_m: 1.0}
roadmap:
  nodes:
    - {x_m: 0.0, y_m: 0.0}
    - {x_m: 2.0, y_m: 0.0}
    - {x_m: 4.0, y_m: 0.0}
  edges:
    - [0, 1]
    - [1, 2]
lepd:
  groups:
    - kind: mutex
      members: [10, 11]
    - kind: independent
      members: [12]
      p_present: 0.25
    - kind: table
      members: [13, 14]
      rows:
        - {present: [], probability: 0.5}
        - {present: [13, 14], probability: 0.5}
scenario:
  start: {x_m: -1.0, y_m: 0.0}
  goal: {x_m: 5.0, y_m: 0.0}
  max_sensor_range_m: 2.0
  connection_radius_m: 1.5
"#;

fn parse(text: &str) -> Result<Map, ConfigError> {
    Map::parse(text, Path::new("test.yaml"))
}

/// The error message for `text`, which must fail validation.
fn error_of(text: &str) -> String {
    match parse(text) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn base_map_loads_with_lookups_groups_and_scenario() {
    let m = parse(BASE).unwrap();
    assert_eq!(m.name(), "small");
    assert_eq!(m.landmarks().len(), 5);
    assert_eq!(m.index_of_id(12), Some(2));
    assert_eq!(m.id_of_index(4), Some(14));
    assert_eq!(m.index_of_id(99), None);
    assert_eq!(m.id_of_index(5), None);
    assert_eq!(m.landmark_positions()[3], Point2::new(3.0, 1.0));
    assert_eq!(m.landmarks()[1].position_std_m, Some(0.1));
    assert_eq!(m.roadmap().len(), 3);
    assert_eq!(m.roadmap().edges().count(), 2);
    assert_eq!(m.groups().len(), 3);
    assert_eq!(m.groups()[0].kind, GroupKind::Mutex);
    assert_eq!(m.groups()[0].members, vec![0, 1]);
    assert_eq!(
        m.groups()[1].kind,
        GroupKind::Independent {
            p_present: vec![0.25]
        }
    );
    assert_eq!(m.group_of(4), Some(2));
    assert_eq!(m.group_of(2), Some(1));
    assert_eq!(m.scenario().start, Some(Point2::new(-1.0, 0.0)));
    assert_eq!(m.scenario().goal, Some(Point2::new(5.0, 0.0)));
    assert_eq!(m.scenario().max_sensor_range_m, Some(2.0));
    assert_eq!(m.scenario().connection_radius_m, Some(1.5));
    assert_eq!(m.scenario().start_heading_rad, 0.0);
}

#[test]
fn landmarks_in_no_group_are_always_present() {
    let text = BASE.replace("    - kind: mutex\n      members: [10, 11]\n", "");
    let m = parse(&text).unwrap();
    assert_eq!(m.groups().len(), 2);
    assert_eq!(m.group_of(0), None);
    assert_eq!(m.group_of(1), None);
    assert_eq!(m.group_of(2), Some(0));
}

#[test]
fn unknown_landmark_in_a_group_names_the_member() {
    let msg = error_of(&BASE.replace("members: [10, 11]", "members: [10, 17]"));
    assert_eq!(
        msg,
        "test.yaml: field `lepd.groups[0].members[1]`: unknown landmark id 17"
    );
}

#[test]
fn landmark_in_two_groups_is_rejected() {
    let msg = error_of(&BASE.replace("members: [12]", "members: [11]"));
    assert_eq!(
        msg,
        "test.yaml: field `lepd.groups[1].members[0]`: landmark id 11 is already in lepd.groups[0]"
    );
    let msg = error_of(&BASE.replace("members: [10, 11]", "members: [10, 10]"));
    assert!(
        msg.contains("lepd.groups[0].members[1]") && msg.contains("twice"),
        "{msg}"
    );
}

#[test]
fn duplicate_landmark_ids_are_rejected() {
    let msg = error_of(&BASE.replace("{id: 13,", "{id: 11,"));
    assert_eq!(
        msg,
        "test.yaml: field `landmarks[3].id`: `11` is listed twice (also landmarks[1].id)"
    );
}

#[test]
fn probabilities_outside_unit_interval_or_nan_are_rejected() {
    for bad in ["1.5", "-0.1", ".nan", ".inf"] {
        let msg = error_of(&BASE.replace("p_present: 0.25", &format!("p_present: {bad}")));
        assert!(
            msg.contains("field `lepd.groups[1].p_present`") && msg.contains("probability"),
            "{bad}: {msg}"
        );
    }
    let msg = error_of(&BASE.replace(
        "probability: 0.5}\n        - {present: [13, 14]",
        "probability: 2.0}\n        - {present: [13, 14]",
    ));
    assert!(msg.contains("lepd.groups[2].rows[0].probability"), "{msg}");
}

#[test]
fn table_must_sum_to_one() {
    let msg = error_of(&BASE.replace(
        "{present: [13, 14], probability: 0.5}",
        "{present: [13, 14], probability: 0.4}",
    ));
    assert!(
        msg.contains("field `lepd.groups[2].rows`") && msg.contains("sum to 0.9"),
        "{msg}"
    );
}

#[test]
fn table_rows_must_name_members_once_and_not_repeat() {
    let msg = error_of(&BASE.replace("{present: [13, 14],", "{present: [13, 12],"));
    assert!(
        msg.contains("lepd.groups[2].rows[1].present[1]") && msg.contains("not a member"),
        "{msg}"
    );
    let msg = error_of(&BASE.replace("{present: [13, 14],", "{present: [],"));
    assert!(
        msg.contains("lepd.groups[2].rows[1].present") && msg.contains("rows[0]"),
        "{msg}"
    );
}

#[test]
fn disconnected_roadmap_is_rejected() {
    let msg = error_of(&BASE.replace("    - [1, 2]\n", ""));
    assert_eq!(
        msg,
        "test.yaml: field `roadmap.edges`: the roadmap is disconnected: node 2 cannot be reached from node 0"
    );
}

#[test]
fn bad_edge_index_is_rejected() {
    let msg = error_of(&BASE.replace("- [1, 2]", "- [1, 3]"));
    assert_eq!(
        msg,
        "test.yaml: field `roadmap.edges[1]`: node index 3 does not exist (there are 3 nodes)"
    );
    let msg = error_of(&BASE.replace("- [1, 2]", "- [2, 2]"));
    assert!(
        msg.contains("roadmap.edges[1]") && msg.contains("itself"),
        "{msg}"
    );
}

#[test]
fn unknown_keys_are_rejected_with_the_file_name() {
    let msg = error_of(&BASE.replace("p_present: 0.25", "p_presnt: 0.25"));
    assert!(
        msg.starts_with("test.yaml") && msg.contains("p_presnt"),
        "{msg}"
    );
    let msg = error_of(&BASE.replace("kind: mutex", "kind: mutual"));
    assert!(
        msg.starts_with("test.yaml") && msg.contains("mutual"),
        "{msg}"
    );
}

#[test]
fn parameters_of_another_kind_are_rejected() {
    let msg = error_of(&BASE.replace(
        "      members: [10, 11]\n",
        "      members: [10, 11]\n      p_present: 0.5\n",
    ));
    assert_eq!(
        msg,
        "test.yaml: field `lepd.groups[0].p_present`: not a parameter of a mutex group"
    );
}

#[test]
fn latent_needs_both_parameters_and_independent_lengths_match() {
    let latent = BASE.replace(
        "kind: mutex\n      members: [10, 11]\n",
        "kind: latent\n      members: [10, 11]\n      p_no_landmarks: 0.5\n",
    );
    let msg = error_of(&latent);
    assert!(
        msg.contains("lepd.groups[0].p_present_given_any") && msg.contains("required"),
        "{msg}"
    );
    let ok = latent.replace(
        "p_no_landmarks: 0.5\n",
        "p_no_landmarks: 0.5\n      p_present_given_any: 0.75\n",
    );
    let m = parse(&ok).unwrap();
    assert_eq!(
        m.groups()[0].kind,
        GroupKind::Latent {
            p_no_landmarks: 0.5,
            p_present_given_any: 0.75
        }
    );
    let msg = error_of(&BASE.replace("p_present: 0.25", "p_present_each: [0.1, 0.2]"));
    assert!(
        msg.contains("lepd.groups[1].p_present_each") && msg.contains("2 values"),
        "{msg}"
    );
    let msg = error_of(&BASE.replace(
        "p_present: 0.25",
        "p_present_each: [0.1]\n      p_present: 0.3",
    ));
    assert!(msg.contains("exactly one"), "{msg}");
}

#[test]
fn scenario_values_are_validated() {
    let msg = error_of(&BASE.replace("max_sensor_range_m: 2.0", "max_sensor_range_m: -2.0"));
    assert!(msg.contains("scenario.max_sensor_range_m"), "{msg}");
    let msg = error_of(&BASE.replace("goal: {x_m: 5.0,", "goal: {x_m: .nan,"));
    assert!(msg.contains("scenario.goal.x_m"), "{msg}");
}

#[test]
fn roadmap_needs_exactly_one_form() {
    let grid = "  grid: {origin: {x_m: 0.0, y_m: 0.0}, spacing_m: 1.0, nx: 2, ny: 2}\n";
    let both = BASE.replace("roadmap:\n", &format!("roadmap:\n{grid}"));
    assert!(error_of(&both).contains("not both"));
    let only_grid = BASE.replace(
        "  nodes:\n    - {x_m: 0.0, y_m: 0.0}\n    - {x_m: 2.0, y_m: 0.0}\n    - {x_m: 4.0, y_m: 0.0}\n  edges:\n    - [0, 1]\n    - [1, 2]\n",
        grid,
    );
    let m = parse(&only_grid).unwrap();
    assert_eq!(m.roadmap().len(), 4);
    let msg = error_of(&only_grid.replace("spacing_m: 1.0", "spacing_m: 0.0"));
    assert!(msg.contains("roadmap.grid.spacing_m"), "{msg}");
}

#[test]
fn to_yaml_round_trips_and_is_deterministic() {
    let m = parse(BASE).unwrap();
    let text = m.to_yaml();
    assert_eq!(text, m.to_yaml());
    let back = parse(&text).unwrap();
    assert_eq!(back.spec(), m.spec());
    assert_eq!(back.to_yaml(), text);
}

#[test]
fn floats_survive_the_writer_exactly() {
    let mut spec = parse(BASE).unwrap().spec().clone();
    let tricky = [
        0.1,
        1e-6,
        1.0 - 1e-6,
        1.0,
        -0.0,
        123456789.123,
        1e300,
        5e-324,
        std::f64::consts::PI,
    ];
    for (l, &x) in spec.landmarks.iter_mut().zip(tricky.iter().cycle()) {
        l.x_m = x;
        l.y_m = -x * 3.0;
    }
    if let Some(g) = spec.lepd.groups.get_mut(1) {
        g.p_present = Some(1.0 - 1e-6);
    }
    let text = spec.to_yaml();
    let back = parse(&text).unwrap();
    assert_eq!(back.spec(), &spec, "{text}");
}

#[test]
fn every_shipped_map_loads_and_round_trips() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps");
    let mut count = 0;
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    entries.sort();
    for path in entries {
        let m = Map::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let back = Map::parse(&m.to_yaml(), &path).unwrap();
        assert_eq!(back.spec(), m.spec(), "{}", path.display());
        let svg = svg::render(&m, &svg::Overlay::default());
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        let squares = svg
            .lines()
            .filter(|l| l.starts_with("<rect ") && l.contains(r#"width="8""#))
            .count();
        assert_eq!(squares, m.landmarks().len(), "{}", path.display());
        count += 1;
    }
    assert!(count >= 4, "expected the shipped maps in {}", dir.display());
}

fn shipped(name: &str) -> Map {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("maps")
        .join(name);
    Map::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn mutex_stress_map_is_the_reference_scenario() {
    let m = shipped("mutex-stress.yaml");
    let nodes = m.roadmap().nodes();
    assert_eq!(
        nodes,
        &[
            Point2::new(3.0, 3.0),
            Point2::new(3.0, 0.0),
            Point2::new(3.0, -3.0)
        ]
    );
    assert_eq!(
        m.landmark_positions(),
        &[Point2::new(3.0, 4.0), Point2::new(3.0, -4.0)]
    );
    assert_eq!(m.groups().len(), 1);
    assert_eq!(m.groups()[0].kind, GroupKind::Mutex);
    let sc = m.scenario();
    assert_eq!(sc.start, Some(Point2::origin()));
    assert_eq!(sc.goal, Some(Point2::new(6.0, 0.0)));
    assert_eq!(sc.max_sensor_range_m, Some(3.0));
    // Start and goal reach every node; each landmark is in range of exactly one node.
    let radius = sc.connection_radius_m.unwrap();
    for p in [sc.start.unwrap(), sc.goal.unwrap()] {
        assert_eq!(m.roadmap().nodes_within(&p, radius), vec![0, 1, 2]);
    }
    for (l, node) in m.landmark_positions().iter().zip([0usize, 2]) {
        assert_eq!(m.roadmap().nodes_within(l, 3.0), vec![node]);
    }
    let ind = shipped("independent-stress.yaml");
    assert_eq!(ind.roadmap(), m.roadmap());
    assert_eq!(ind.landmarks(), m.landmarks());
    assert_eq!(
        ind.groups()[0].kind,
        GroupKind::Independent {
            p_present: vec![0.5, 0.5]
        }
    );
}

#[test]
fn paper_grid_map_has_the_paper_roadmap_and_100_landmarks() {
    let m = shipped("paper-grid.yaml");
    let grid = Roadmap::grid(Point2::origin(), 10.0, 11, 11, true).unwrap();
    assert_eq!(m.roadmap(), &grid);
    assert_eq!(m.landmarks().len(), 100);
    let kinds: Vec<&str> = m.groups().iter().map(|g| g.kind.name()).collect();
    assert_eq!(
        kinds,
        ["independent", "latent", "latent", "mutex", "mutex", "table"]
    );
    let always = (0..100).filter(|&i| m.group_of(i).is_none()).count();
    assert_eq!(always, 31);
}

#[test]
fn killian_map_contains_the_papers_plans_with_mutex_tags_near_nodes_6_and_9() {
    let m = shipped("killian.yaml");
    let r = m.roadmap();
    assert_eq!(r.len(), 16);
    for plan in [&[0usize, 5, 6, 10, 15][..], &[0, 1, 6, 9, 14, 15][..]] {
        for w in plan.windows(2) {
            assert!(r.neighbours(w[0]).contains(&w[1]), "edge {w:?} missing");
        }
    }
    let sc = m.scenario();
    let radius = sc.connection_radius_m.unwrap();
    assert_eq!(r.nodes_within(&sc.start.unwrap(), radius), vec![0]);
    assert_eq!(r.nodes_within(&sc.goal.unwrap(), radius), vec![15]);
    let range = sc.max_sensor_range_m.unwrap();
    assert_eq!(range, 2.5);
    let mutex = m
        .groups()
        .iter()
        .find(|g| g.kind == GroupKind::Mutex)
        .unwrap();
    let ids: Vec<u32> = mutex
        .members
        .iter()
        .filter_map(|&i| m.id_of_index(i))
        .collect();
    assert_eq!(ids, [206, 209]);
    for (&i, node) in mutex.members.iter().zip([6usize, 9]) {
        assert_eq!(
            r.nodes_within(&m.landmark_positions()[i], range),
            vec![node]
        );
    }
    // Every edge is drivable: a few metres long.
    for (a, b) in r.edges() {
        let len = (r.nodes()[a] - r.nodes()[b]).norm();
        assert!((4.9..7.1).contains(&len), "edge {a}-{b} is {len} m");
    }
}

#[test]
fn svg_draws_every_landmark_node_edge_and_the_path_in_the_right_place() {
    let m = shipped("mutex-stress.yaml");
    let overlay = svg::Overlay {
        title: "a <title> & more".to_string(),
        start: m.scenario().start,
        goal: m.scenario().goal,
        path: vec![
            Point2::new(0.0, 0.0),
            Point2::new(3.0, 3.0),
            Point2::new(3.0, 0.0),
            Point2::new(6.0, 0.0),
        ],
        sensor_range_m: Some(3.0),
    };
    let text = svg::render(&m, &overlay);
    assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
    let tags = |name: &str| -> Vec<&str> {
        text.lines()
            .filter(|l| l.starts_with(&format!("<{name} ")))
            .collect()
    };
    let num = |tag: &str, attr: &str| -> f64 {
        let key = format!(" {attr}=\"");
        let rest = &tag[tag.find(&key).unwrap() + key.len()..];
        rest[..rest.find('"').unwrap()].parse().unwrap()
    };
    // Pixel frame, from the map alone: everything drawn spans x -> [0, 6], y -> [-4, 4]; padded
    // by the 3 m sensor range that is 12 m across 800 px, so 200/3 px per metre, with a 40 px
    // margin and the top edge at y = 7 m.
    let scale = 800.0 / 12.0;
    let px = |x: f64, y: f64| (40.0 + (x + 3.0) * scale, 40.0 + (7.0 - y) * scale);
    // One 8 px square per landmark, in the mutex group's colour, centred on its position.
    let marks: Vec<&str> = tags("rect")
        .into_iter()
        .filter(|r| r.contains(r#"width="8""#))
        .collect();
    assert_eq!(marks.len(), 2, "{text}");
    for (mark, (x, y)) in marks.iter().zip([(3.0, 4.0), (3.0, -4.0)]) {
        assert!(mark.contains(r##"fill="#D62728""##), "{mark}");
        let (ex, ey) = px(x, y);
        assert!((num(mark, "x") + 4.0 - ex).abs() <= 1.0, "{mark} vs {ex}");
        assert!((num(mark, "y") + 4.0 - ey).abs() <= 1.0, "{mark} vs {ey}");
    }
    // Two roadmap edges, three nodes, a sensor-range circle of 3 m (200 px) per landmark.
    assert_eq!(
        tags("polyline")
            .iter()
            .filter(|l| l.contains(r##"stroke="#BBBBBB""##))
            .count(),
        2
    );
    let circles = tags("circle");
    assert_eq!(
        circles
            .iter()
            .filter(|c| c.contains(r##"fill="#777777""##))
            .count(),
        3
    );
    let ranges: Vec<&&str> = circles
        .iter()
        .filter(|c| c.contains(r#"fill="none""#))
        .collect();
    assert_eq!(ranges.len(), 2);
    assert!(ranges.iter().all(|c| (num(c, "r") - 200.0).abs() <= 1.0));
    // Start (green) and goal (red) markers where the scenario puts them.
    for (colour, (x, y)) in [("#00A000", (0.0, 0.0)), ("#E00000", (6.0, 0.0))] {
        let c = circles
            .iter()
            .find(|c| c.contains(&format!(r#"fill="{colour}""#)))
            .expect("start/goal drawn");
        let (ex, ey) = px(x, y);
        assert!((num(c, "cx") - ex).abs() <= 1.0 && (num(c, "cy") - ey).abs() <= 1.0);
    }
    // Title escaped by the backend, labels and legend present.
    assert!(text.contains("a &lt;title&gt; &amp; more"));
    assert!(!text.contains("<title>"));
    assert!(text.contains("group 0: mutex (2 landmarks), exactly one present"));
    assert!(text.contains("always present"));
    for label in ["start", "goal", "0", "1", "2"] {
        assert!(text.contains(&format!(">\n{label}\n</text>")), "{label}");
    }
    // The path: one polyline through the four points, at their pixel positions.
    let poly = tags("polyline")
        .into_iter()
        .find(|l| l.contains(r##"stroke="#0050FF""##))
        .expect("path drawn");
    let pts: Vec<(f64, f64)> = poly
        .split("points=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect();
    assert_eq!(pts.len(), 4);
    for (got, want) in pts.iter().zip(&overlay.path) {
        let (ex, ey) = px(want.x, want.y);
        assert!(
            (got.0 - ex).abs() <= 1.0 && (got.1 - ey).abs() <= 1.0,
            "{got:?} vs {want}"
        );
    }
    assert_eq!(pts[0].1, pts[3].1);
    assert!(pts[3].0 > pts[0].0);
    // Equal scale on both axes: (0,0)->(3,3) spans as many pixels across as down.
    assert!(((pts[1].0 - pts[0].0) - (pts[0].1 - pts[1].1)).abs() <= 1.0);
    assert!(pts[1].1 < pts[2].1);
}

#[test]
fn lepd_is_the_product_of_the_groups() {
    let m = parse(BASE).unwrap();
    let lepd = m.lepd();
    assert_eq!(lepd.members().len(), 5);
    let p = |pairs: &[(u32, bool)]| {
        let mut a = crate::lepd::Assignment::new();
        for &(id, present) in pairs {
            a.set(m.index_of_id(id).unwrap(), present);
        }
        lepd.log_prob(&a).exp()
    };
    // mutex {10, 11}: exactly one present
    assert!((p(&[(10, true)]) - 0.5).abs() < 1e-12);
    assert_eq!(p(&[(10, true), (11, true)]), 0.0);
    assert_eq!(p(&[(10, false), (11, false)]), 0.0);
    // independent {12}: 0.25
    assert!((p(&[(12, true)]) - 0.25).abs() < 1e-12);
    // table {13, 14}: both or neither, 0.5 each
    assert!((p(&[(13, true), (14, true)]) - 0.5).abs() < 1e-12);
    assert_eq!(p(&[(13, true), (14, false)]), 0.0);
    // groups are independent of each other
    assert!((p(&[(10, true), (12, true), (13, false)]) - 0.5 * 0.25 * 0.5).abs() < 1e-12);
    // a landmark in no group is always present
    let text = BASE.replace("    - kind: mutex\n      members: [10, 11]\n", "");
    let m = parse(&text).unwrap();
    assert!(!m.lepd().members().contains(0));
    let mut a = crate::lepd::Assignment::new();
    a.set(0, false);
    assert_eq!(m.lepd().log_prob(&a), f64::NEG_INFINITY);
}

/// Every numeric key of every shipped map (and of the test map, which has every group kind),
/// set in turn to NaN, infinities or 1e308 (floats) or 1e308, -1, 1.5 (integers), is refused
/// with the file named, floats with their key named too.
#[test]
fn every_numeric_key_of_every_shipped_map_refuses_values_at_the_edges() {
    use crate::config::edge_values::{
        BAD_FLOATS, BAD_INTEGERS, key_name, numeric_leaves, with_leaf,
    };
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps");
    let mut files: Vec<(PathBuf, String)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            (p, text)
        })
        .collect();
    files.sort();
    files.push((dir.join("base.yaml"), BASE.to_string()));
    let mut checked = 0;
    for (path, text) in &files {
        let spec: MapSpec = config::parse_yaml(text, path).unwrap();
        let v = serde_json::to_value(&spec).unwrap();
        // The serde form itself loads: only the edited value makes a difference.
        let same: MapSpec = config::parse_yaml(&serde_json::to_string(&v).unwrap(), path).unwrap();
        assert_eq!(same, spec);
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        for (leaf, is_float) in numeric_leaves(&v) {
            let key = key_name(&leaf);
            let bad: &[&str] = if is_float { &BAD_FLOATS } else { &BAD_INTEGERS };
            for lit in bad {
                let e = match Map::parse(&with_leaf(&v, &leaf, lit), path) {
                    Ok(_) => panic!("{name}: `{key}: {lit}` was accepted"),
                    Err(e) => e.to_string(),
                };
                assert!(e.contains(&name), "{key}: {lit}: {e}");
                if is_float {
                    assert!(e.contains(&format!("`{key}`")), "{key}: {lit}: {e}");
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 500, "only {checked} edge values tried");
}

#[test]
fn a_grid_too_large_to_allocate_is_refused_before_allocating() {
    let grid = |nx: &str, ny: &str| {
        format!(
            "name: g\nlandmarks: []\nroadmap:\n  grid: {{origin: {{x_m: 0, y_m: 0}}, spacing_m: 1, nx: {nx}, ny: {ny}}}\n"
        )
    };
    assert_eq!(parse(&grid("3", "4")).unwrap().roadmap().len(), 12);
    for (nx, ny, key) in [
        ("4294967296", "4294967296", "roadmap.grid.nx"),
        ("100000", "100000", "roadmap.grid"),
        ("100001", "1", "roadmap.grid.nx"),
        ("1", "2000000", "roadmap.grid.ny"),
    ] {
        let e = parse(&grid(nx, ny)).unwrap_err().to_string();
        assert!(e.contains(key), "{nx} x {ny}: {e}");
    }
    // A grid that runs past the map frame's coordinate range.
    let far = "name: g\nlandmarks: []\nroadmap:\n  grid: {origin: {x_m: 0, y_m: 0}, spacing_m: 100000, nx: 100, ny: 1}\n";
    let e = parse(far).unwrap_err().to_string();
    assert!(e.contains("roadmap.grid.nx") && e.contains("beyond"), "{e}");
}

#[test]
fn endless_map_files_are_refused() {
    let e = Map::load(Path::new("/dev/zero")).unwrap_err().to_string();
    assert!(e.contains("/dev/zero") && e.contains("limit"), "{e}");
}
