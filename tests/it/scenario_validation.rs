//! Scenario files: every bundled file loads, and every kind of bad file is refused with an
//! error that names the file and the field (or the line and column, for syntax errors).
//!
//! The bad cases are made by editing the text of a bundled file, so each test states only
//! what it breaks.

use std::fs;
use std::path::{Path, PathBuf};

use wholearm::scenario::{
    limits, parse_epsilon, FieldError, LearnerOverrides, Scenario, ScenarioError, TimeoutMode,
};

/// The name the edited texts are parsed under; every error message must carry it.
const BAD_FILE: &str = "edited_scenario.ron";

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn bundled_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = fs::read_dir(scenarios_dir())
        .expect("scenarios/ exists")
        .map(|entry| entry.expect("readable entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    files
}

/// The text of a bundled file with the first occurrence of `from` replaced by `to`.
fn edit(file: &str, from: &str, to: &str) -> String {
    let text = fs::read_to_string(scenarios_dir().join(file)).expect("bundled file reads");
    assert!(text.contains(from), "{file} does not contain {from:?}");
    text.replacen(from, to, 1)
}

fn parse_edited(file: &str, from: &str, to: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_ron_str(&edit(file, from, to), Path::new(BAD_FILE))
}

/// Asserts a refusal of `field` and returns the whole message.
fn expect_invalid(result: Result<Scenario, ScenarioError>, expected_field: &str) -> String {
    let err = result.expect_err("the edited scenario must be refused");
    let message = err.to_string();
    match &err {
        ScenarioError::Invalid {
            file,
            field,
            reason,
        } => {
            assert_eq!(field, expected_field, "wrong field; message: {message}");
            assert_eq!(file, Path::new(BAD_FILE));
            assert!(!reason.is_empty());
        }
        other => panic!("expected ScenarioError::Invalid, got {other:?}"),
    }
    assert!(message.contains(BAD_FILE), "no file in: {message}");
    assert!(message.contains(expected_field), "no field in: {message}");
    message
}

/// Asserts a syntax error with a position and returns the whole message.
fn expect_syntax(result: Result<Scenario, ScenarioError>) -> String {
    let err = result.expect_err("the edited scenario must be refused");
    let message = err.to_string();
    match &err {
        ScenarioError::Syntax {
            file, line, column, ..
        } => {
            assert_eq!(file, Path::new(BAD_FILE));
            assert!(*line >= 1 && *column >= 1, "no position: {message}");
            assert!(
                message.starts_with(&format!("{BAD_FILE}:{line}:{column}: ")),
                "not file:line:column: {message}"
            );
        }
        other => panic!("expected ScenarioError::Syntax, got {other:?}"),
    }
    message
}

// ---------------------------------------------------------------------------------------
// The bundled files

#[test]
fn every_bundled_scenario_loads_and_round_trips() {
    let files = bundled_files();
    assert!(
        files.len() >= 8,
        "expected the 8 bundled scenarios, found {files:?}"
    );
    for path in files {
        let scenario = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let stem = path.file_stem().unwrap().to_string_lossy();
        assert_eq!(scenario.name, stem, "name differs from the file name");
        let again = Scenario::from_ron_str(&scenario.to_ron_string(), &path)
            .unwrap_or_else(|e| panic!("round trip of {}: {e}", path.display()));
        assert_eq!(again, scenario);
    }
}

#[test]
fn reference_scenarios_carry_the_reference_numbers() {
    let dual = Scenario::load(scenarios_dir().join("dual_arm_large_box.ron")).unwrap();
    assert!((dual.reach() - 0.901).abs() < 1e-6);
    assert_eq!(dual.action_count(), 27);
    assert_eq!(dual.state_dim(), 9);
    assert_eq!(dual.test_region.points().len(), 100);
    assert_eq!(dual.training.multiple.len(), 6);
    let single = Scenario::load(scenarios_dir().join("single_arm_small_box.ron")).unwrap();
    assert_eq!(single.action_count(), 27);
    assert_eq!(single.state_dim(), 6);
    assert_eq!(single.test_region.center, [0.25, 0.6]);
    let circle = Scenario::load(scenarios_dir().join("single_arm_circle.ron")).unwrap();
    assert_eq!(circle.state_dim(), 5, "a disc has no orientation feature");
}

#[test]
fn a_file_on_disk_is_named_in_its_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.ron");
    fs::write(
        &path,
        edit("dual_arm_large_box.ron", "mass: 1.0", "mass: -1.0"),
    )
    .unwrap();
    let message = Scenario::load(&path).unwrap_err().to_string();
    assert!(
        message.contains("broken.ron") && message.contains("object.mass"),
        "{message}"
    );
    let missing = Scenario::load(dir.path().join("absent.ron")).unwrap_err();
    assert!(matches!(missing, ScenarioError::Io { .. }), "{missing:?}");
    assert!(missing.to_string().contains("absent.ron"));
}

// ---------------------------------------------------------------------------------------
// Syntax: unknown and missing fields

#[test]
fn unknown_field_is_refused_with_its_position() {
    let result = parse_edited(
        "dual_arm_large_box.ron",
        "shoulder: (0.188, 0.0),",
        "shoulder: (0.188, 0.0),\n        elbow_height: 0.3,",
    );
    let message = expect_syntax(result);
    assert!(message.contains("elbow_height"), "{message}");
}

#[test]
fn unknown_field_in_a_shape_is_refused() {
    let result = parse_edited(
        "dual_arm_large_box.ron",
        "Box(half_extents: (0.15, 0.15))",
        "Box(half_extents: (0.15, 0.15), height: 0.3)",
    );
    let message = expect_syntax(result);
    assert!(message.contains("height"), "{message}");
}

#[test]
fn missing_field_is_refused_with_its_position() {
    let result = parse_edited("dual_arm_large_box.ron", "mass: 1.0,", "");
    let message = expect_syntax(result);
    assert!(message.contains("mass"), "{message}");
}

// ---------------------------------------------------------------------------------------
// Values

#[test]
fn zero_box_size_is_refused() {
    let result = parse_edited(
        "dual_arm_large_box.ron",
        "half_extents: (0.15, 0.15)",
        "half_extents: (0.0, 0.15)",
    );
    expect_invalid(result, "object.shape.half_extents");
}

#[test]
fn negative_circle_radius_is_refused() {
    let result = parse_edited("single_arm_circle.ron", "radius: 0.12", "radius: -0.12");
    expect_invalid(result, "object.shape.radius");
}

#[test]
fn zero_link_mass_is_refused() {
    let result = parse_edited("dual_arm_large_box.ron", "mass: 2.3", "mass: 0.0");
    expect_invalid(result, "robot.links[1].mass");
}

#[test]
fn zero_link_length_is_refused() {
    let result = parse_edited("dual_arm_large_box.ron", "length: 0.180", "length: 0.0");
    expect_invalid(result, "robot.links[2].length");
}

#[test]
fn nan_is_refused() {
    let result = parse_edited("dual_arm_large_box.ron", "kp: 40.0", "kp: NaN");
    let message = expect_invalid(result, "robot.links[1].kp");
    assert!(message.contains("NaN"), "{message}");
}

#[test]
fn infinity_is_refused() {
    let result = parse_edited("dual_arm_large_box.ron", "gravity: 9.81", "gravity: inf");
    let message = expect_invalid(result, "physics.gravity");
    assert!(message.contains("inf"), "{message}");
}

#[test]
fn nan_in_a_vertex_is_refused() {
    let result = parse_edited("single_arm_triangle.ron", "(0.0, 0.12)", "(NaN, 0.12)");
    expect_invalid(result, "object.shape.vertices[0]");
}

#[test]
fn infinite_reward_is_refused() {
    let result = parse_edited("dual_arm_large_box.ron", "goal: 10.0", "goal: -inf");
    expect_invalid(result, "rewards.goal");
}

#[test]
fn non_convex_polygon_is_refused() {
    // Pull the +x vertex of the hexagon inside: a reflex corner.
    let result = parse_edited("single_arm_hexagon.ron", "(0.11, 0.0)", "(0.02, 0.0)");
    let message = expect_invalid(result, "object.shape.vertices");
    assert!(message.contains("convex"), "{message}");
}

#[test]
fn collinear_polygon_vertex_is_refused() {
    // A vertex on the straight line between its neighbours.
    let result = parse_edited(
        "single_arm_triangle.ron",
        "(0.103923045, -0.06),",
        "(0.0, -0.06), (0.103923045, -0.06),",
    );
    let message = expect_invalid(result, "object.shape.vertices");
    assert!(message.contains("collinear"), "{message}");
}

#[test]
fn clockwise_polygon_is_refused() {
    let result = parse_edited(
        "single_arm_triangle.ron",
        "(-0.103923045, -0.06),\n            (0.103923045, -0.06),",
        "(0.103923045, -0.06),\n            (-0.103923045, -0.06),",
    );
    let message = expect_invalid(result, "object.shape.vertices");
    assert!(message.contains("clockwise"), "{message}");
}

#[test]
fn polygon_with_two_vertices_is_refused() {
    let result = parse_edited("single_arm_triangle.ron", "(0.0, 0.12),", "");
    expect_invalid(result, "object.shape.vertices");
}

#[test]
fn empty_compound_is_refused() {
    let text = edit("dual_arm_l_shape.ron", "Box(center: (-0.06, 0.04)", "// ");
    let text = text.replacen("Box(center: (0.09, -0.06)", "// ", 1);
    expect_invalid(
        Scenario::from_ron_str(&text, Path::new(BAD_FILE)),
        "object.shape.parts",
    );
}

#[test]
fn lower_limit_above_upper_is_refused() {
    let result = parse_edited(
        "dual_arm_large_box.ron",
        "limits: (-0.3, 2.3)",
        "limits: (2.3, -0.3)",
    );
    expect_invalid(result, "robot.links[0].limits");
}

#[test]
fn limits_excluding_the_zero_pose_are_refused() {
    let result = parse_edited(
        "dual_arm_large_box.ron",
        "limits: (-0.3, 2.3)",
        "limits: (0.1, 2.3)",
    );
    let message = expect_invalid(result, "robot.links[0].limits");
    assert!(message.contains("zero pose"), "{message}");
}

#[test]
fn too_many_links_are_refused() {
    let link = "(length: 0.180, radius: 0.035, mass: 1.2, limits: (-0.3, 2.3),\n             kp: 4.0, kd: 0.65, torque_max: 10.0),";
    let result = parse_edited("dual_arm_large_box.ron", link, &[link; 3].join("\n"));
    expect_invalid(result, "robot.links");
}

#[test]
fn gamma_above_one_is_refused() {
    let result = parse_edited("dual_arm_large_box.ron", "gamma: 0.99", "gamma: 1.01");
    expect_invalid(result, "learner.gamma");
}

#[test]
fn epsilon_outside_the_unit_interval_is_refused() {
    let result = parse_edited(
        "dual_arm_large_box.ron",
        "epsilon: InverseT",
        "epsilon: Constant(1.5)",
    );
    expect_invalid(result, "learner.epsilon");
}

#[test]
fn empty_training_case_is_refused() {
    let result = parse_edited(
        "dual_arm_large_box.ron",
        "single: [(0.0, 0.56)]",
        "single: []",
    );
    expect_invalid(result, "training.single");
}

#[test]
fn joint_tolerance_above_delta_is_refused() {
    let result = parse_edited(
        "dual_arm_large_box.ron",
        "joint_tolerance: 0.033",
        "joint_tolerance: 0.2",
    );
    expect_invalid(result, "control.joint_tolerance");
}

// ---------------------------------------------------------------------------------------
// Geometry of the start states

#[test]
fn test_region_centre_inside_the_torso_is_refused() {
    let result = parse_edited(
        "dual_arm_large_box.ron",
        "center: (0.0, 0.56)",
        "center: (0.0, -0.1)",
    );
    let message = expect_invalid(result, "test_region.center");
    assert!(message.contains("torso"), "{message}");
}

#[test]
fn test_region_centre_on_the_arm_is_refused() {
    // The small box's near face would sit at y = 0.02, inside the upper arm (y ≤ 0.05).
    let result = parse_edited(
        "single_arm_small_box.ron",
        "center: (0.25, 0.6)",
        "center: (0.4, 0.1)",
    );
    let message = expect_invalid(result, "test_region.center");
    assert!(message.contains("right link 1"), "{message}");
}

#[test]
fn test_point_on_the_left_arm_is_refused() {
    // A 1 m region: its first (near left) corner lies on the left arm.
    let result = parse_edited("dual_arm_large_box.ron", "size: 0.254", "size: 1.0");
    let message = expect_invalid(result, "test_region");
    assert!(
        message.contains("test point 0") && message.contains("left link"),
        "{message}"
    );
}

#[test]
fn rotated_start_overlapping_the_arm_is_refused() {
    // With the region centred at (0.3, 0.41) the near row sits at y = 0.283. Lying flat,
    // the long rectangle (half height 0.08) clears the upper arm (y ≤ 0.05); turned a
    // quarter turn (half height 0.25) it reaches down to y = 0.033 and overlaps it.
    let text = edit(
        "dual_arm_long_rectangle.ron",
        "rotation: 0.0",
        "rotation: 1.5707964",
    );
    let text = text.replacen("center: (0.0, 0.48)", "center: (0.3, 0.41)", 1);
    let message = expect_invalid(
        Scenario::from_ron_str(&text, Path::new(BAD_FILE)),
        "test_region",
    );
    assert!(message.contains("right link"), "{message}");
}

#[test]
fn training_start_beyond_reach_is_refused() {
    let result = parse_edited("dual_arm_large_box.ron", "(0.0, 0.687)", "(0.0, 0.95)");
    let message = expect_invalid(result, "training.multiple[5]");
    assert!(
        message.contains("0.9500") && message.contains("0.9010"),
        "distance and reach must be given: {message}"
    );
}

#[test]
fn training_start_overlapping_the_torso_is_refused() {
    let result = parse_edited("single_arm_small_box.ron", "(0.25, 0.727)", "(0.1, -0.05)");
    let message = expect_invalid(result, "training.multiple[5]");
    assert!(message.contains("torso"), "{message}");
}

#[test]
fn a_start_exactly_touching_the_torso_is_allowed() {
    // A disc of radius 0.12 centred 0.12 above the front face (and well clear of the
    // arms, which sit 0.188 m out to the side) touches the torso without penetrating.
    let text = edit(
        "single_arm_circle.ron",
        "single: [(0.25, 0.6)]",
        "single: [(0.0, 0.12)]",
    );
    Scenario::from_ron_str(&text, Path::new(BAD_FILE)).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn readme_example_loads() {
    let readme = fs::read_to_string(scenarios_dir().join("README.md")).unwrap();
    let start = readme.find("```ron\n").expect("README has a ron example") + "```ron\n".len();
    let end = start + readme[start..].find("```").unwrap();
    let scenario = Scenario::from_ron_str(&readme[start..end], Path::new("README.md"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scenario.state_dim(), 5);
}

// ---------------------------------------------------------------------------------------
// Sizes that drive an allocation or the running time (`wholearm::scenario::limits`)

#[test]
fn a_test_grid_beyond_memory_is_refused_before_its_points_are_built() {
    // 300² = 90 000 envs in one evaluation used to pass and take over 12 GB.
    let message = expect_invalid(
        parse_edited("dual_arm_large_box.ron", "grid: 10,", "grid: 300,"),
        "test_region.grid",
    );
    assert!(
        message.contains("at most 100") && message.contains("GB"),
        "{message}"
    );
    assert_eq!(limits::MAX_TEST_GRID, 100);
    // The largest allowed grid is accepted.
    parse_edited("dual_arm_large_box.ron", "grid: 10,", "grid: 100,")
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn a_hash_table_beyond_the_weight_budget_is_refused() {
    let message = expect_invalid(
        parse_edited(
            "dual_arm_large_box.ron",
            "hash_size: None,",
            "hash_size: Some(1000000000),",
        ),
        "learner.hash_size",
    );
    // 10^9 × 27 actions × 4 bytes: the size, the limit and the largest allowed.
    assert!(
        message.contains("108.0 GB") && message.contains("4 GiB") && message.contains("39768215"),
        "{message}"
    );
    parse_edited(
        "dual_arm_large_box.ron",
        "hash_size: None,",
        "hash_size: Some(39768215),",
    )
    .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn too_many_tilings_are_refused() {
    let message = expect_invalid(
        parse_edited(
            "dual_arm_large_box.ron",
            "tilings: 4,",
            "tilings: 100000000,",
        ),
        "learner.tilings",
    );
    assert!(message.contains("1024"), "{message}");
}

#[test]
fn a_tile_grid_beyond_the_weight_budget_is_refused() {
    // 7 tilings → 8 divisions: 8^9 × 7 × 27 × 4 bytes = 101 GB without hashing.
    let text = edit("dual_arm_large_box.ron", "tiles: 4,", "tiles: 7,");
    let text = text.replacen("tilings: 4,", "tilings: 7,", 1);
    let message = expect_invalid(
        Scenario::from_ron_str(&text, Path::new(BAD_FILE)),
        "learner.tiles",
    );
    assert!(
        message.contains("4 GiB") && message.contains("hash_size"),
        "{message}"
    );
    // The same grid hashed fits.
    let hashed = text.replacen("hash_size: None,", "hash_size: Some(1048576),", 1);
    Scenario::from_ron_str(&hashed, Path::new(BAD_FILE)).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn an_rbf_grid_beyond_its_limit_is_refused() {
    let text = edit(
        "dual_arm_large_box.ron",
        "features: Tiles,",
        "features: Rbf,",
    );
    let text = text.replacen("tiles: 4,", "tiles: 100,", 1);
    let message = expect_invalid(
        Scenario::from_ron_str(&text, Path::new(BAD_FILE)),
        "learner.tiles",
    );
    assert!(message.contains("RBF"), "{message}");
}

#[test]
fn solver_iterations_are_bounded_by_time() {
    let message = expect_invalid(
        parse_edited(
            "dual_arm_large_box.ron",
            "solver_iterations: 4,",
            "solver_iterations: 1000000,",
        ),
        "physics.solver_iterations",
    );
    assert!(message.contains("at most 64"), "{message}");
}

#[test]
fn a_time_step_outside_its_bounds_is_refused() {
    for (dt, bound) in [("0.000000001", "MIN_DT"), ("10.0", "MAX_DT")] {
        let message = expect_invalid(
            parse_edited(
                "dual_arm_large_box.ron",
                "dt: 0.016666668,",
                &format!("dt: {dt},"),
            ),
            "physics.dt",
        );
        assert!(message.contains(bound), "{message}");
    }
}

#[test]
fn an_action_step_wider_than_the_joint_range_is_refused() {
    // The links' range is [-0.3, 2.3]: 2.6 rad.
    for delta in ["3.0", "1e30"] {
        let text = edit(
            "dual_arm_large_box.ron",
            "delta: 0.1,",
            &format!("delta: {delta},"),
        );
        let message = expect_invalid(
            Scenario::from_ron_str(&text, Path::new(BAD_FILE)),
            "control.delta",
        );
        assert!(message.contains("joint range"), "{message}");
    }
}

#[test]
fn a_huge_name_is_refused_without_being_echoed() {
    let name = "x".repeat(1 << 20);
    let message = expect_invalid(
        parse_edited(
            "dual_arm_large_box.ron",
            "name: \"dual_arm_large_box\"",
            &format!("name: \"{name}\""),
        ),
        "name",
    );
    assert!(message.contains("256"), "{message}");
    assert!(
        message.len() < 400,
        "the name is echoed: {} bytes",
        message.len()
    );
}

#[test]
fn a_compound_whose_contacts_could_exceed_the_closure_test_is_refused() {
    let part = "Box(center: (-0.06, 0.04), half_extents: (0.05, 0.15)),";
    let nine = [part; 8].join("\n");
    let message = expect_invalid(
        parse_edited("dual_arm_l_shape.ron", part, &nine),
        "object.shape.parts",
    );
    assert!(message.contains("MAX_CLOSURE_CONTACTS"), "{message}");
    // Eight parts (the bound) are accepted.
    let eight = [part; 7].join("\n");
    parse_edited("dual_arm_l_shape.ron", part, &eight).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn training_too_long_to_keep_is_refused() {
    let message = expect_invalid(
        parse_edited(
            "dual_arm_large_box.ron",
            "episodes: 50,",
            "episodes: 1000000,",
        ),
        "learner.episodes",
    );
    assert!(message.contains("100000"), "{message}");
    // 100 000 passes × 36 region starts = 3.6 million episodes: allowed; × 1000: not.
    let long = edit(
        "dual_arm_large_box.ron",
        "episodes: 50,",
        "episodes: 100000,",
    );
    Scenario::from_ron_str(&long, Path::new(BAD_FILE)).unwrap_or_else(|e| panic!("{e}"));
    let message = expect_invalid(
        Scenario::from_ron_str(
            &long.replacen("region: 36,", "region: 1000,", 1),
            Path::new(BAD_FILE),
        ),
        "learner.episodes",
    );
    assert!(message.contains("MAX_TRAINING_EPISODES"), "{message}");
}

// ---------------------------------------------------------------------------------------
// Overrides (the options of `train` and `sweep`) go through the same checks

#[test]
fn overrides_are_checked_like_the_file_and_leave_the_scenario_unchanged_on_error() {
    let sc = Scenario::load(scenarios_dir().join("dual_arm_large_box.ron")).unwrap();
    let mut s = sc.clone();
    let FieldError { field, reason } = s
        .apply_overrides(&LearnerOverrides {
            tilings: Some(100_000_000),
            ..Default::default()
        })
        .unwrap_err();
    assert_eq!(field, "learner.tilings", "{reason}");
    assert_eq!(s, sc, "a refused override changed the scenario");
    let FieldError { field, reason } = s
        .apply_overrides(&LearnerOverrides {
            hash_size: Some(1_000_000_000),
            ..Default::default()
        })
        .unwrap_err();
    assert_eq!(field, "learner.hash_size", "{reason}");
    assert_eq!(s, sc);
    // The learner spec alone checks its own values.
    let mut spec = sc.learner.clone();
    let FieldError { field, .. } = spec
        .apply(&LearnerOverrides {
            gamma: Some(1.5),
            ..Default::default()
        })
        .unwrap_err();
    assert_eq!(field, "learner.gamma");
    assert_eq!(spec, sc.learner);
    // Accepted overrides land where the file would put them.
    s.apply_overrides(&LearnerOverrides {
        tiles: Some(3),
        hash_size: Some(4096),
        region_starts: Some(12),
        timeout: Some(TimeoutMode::Truncate),
        time_left: Some(true),
        adaptive_step: Some(false),
        epsilon: Some(parse_epsilon("linear:0.5,0.05,1000").unwrap()),
        ..Default::default()
    })
    .unwrap();
    assert_eq!(
        (s.learner.tiles, s.learner.hash_size, s.training.region),
        (3, Some(4096), 12)
    );
    assert_eq!(s.control.timeout, TimeoutMode::Truncate);
    assert!(s.features.time_left && !s.learner.adaptive_step);
    assert!(parse_epsilon("linear:0.5").is_err());
}

/// A bundled file with its `hold` section replaced by one of `fields`.
fn with_hold(fields: &str) -> Result<Scenario, ScenarioError> {
    let file = "single_arm_small_box.ron";
    let text = std::fs::read_to_string(crate::common::scenarios_dir().join(file)).unwrap();
    let start = text.find("\n    hold: (").expect("a hold section") + 1;
    let end = start + text[start..].find("\n    ),").expect("its end") + "\n    ),".len();
    parse_edited(file, &text[start..end], &format!("    hold: ({fields}),"))
}

#[test]
fn hold_section_defaults_and_reads() {
    let sc = with_hold("").expect("an empty hold section takes every default");
    assert_eq!(sc.hold, wholearm::scenario::HoldSpec::default());
    assert!(sc.hold.enabled && sc.hold.directions == 8 && !sc.hold.table_friction);
    assert_eq!(
        (sc.hold.force_scale, sc.hold.torque_scale, sc.hold.duration),
        (1.0, 1.0, 0.5)
    );
    assert_eq!(
        (sc.hold.max_displacement, sc.hold.max_rotation),
        (0.02, 0.1)
    );
    let sc = with_hold("enabled: false, directions: 4, duration: 0.25, table_friction: true")
        .expect("valid hold section");
    assert!(!sc.hold.enabled && sc.hold.table_friction);
    assert_eq!((sc.hold.directions, sc.hold.duration), (4, 0.25));
    assert_eq!(wholearm::scenario::hold_steps(0.5, 1.0 / 60.0), 30);
    assert_eq!(wholearm::scenario::hold_steps(1e-6, 1.0 / 60.0), 1);
    let r = parse_edited(
        // A file without the bonus (the reference boxes have one).
        "single_arm_hexagon.ron",
        "timeout: -100.0,            // 35",
        "timeout: -100.0, quality_bonus: 2.5, // 35",
    )
    .expect("quality bonus");
    assert_eq!(r.rewards.quality_bonus, 2.5);
}

#[test]
fn bad_hold_values_are_refused_with_their_field() {
    expect_invalid(with_hold("directions: 0"), "hold.directions");
    let m = expect_invalid(with_hold("directions: 65"), "hold.directions");
    assert!(m.contains("MAX_HOLD_DIRECTIONS"), "{m}");
    expect_invalid(with_hold("force_scale: -1.0"), "hold.force_scale");
    expect_invalid(with_hold("torque_scale: NaN"), "hold.torque_scale");
    expect_invalid(with_hold("duration: 0.0"), "hold.duration");
    expect_invalid(with_hold("max_displacement: 0.0"), "hold.max_displacement");
    expect_invalid(with_hold("max_rotation: inf"), "hold.max_rotation");
    // 60 s at 1/60 s is 3600 steps per run, × 10 runs: over MAX_HOLD_STEPS.
    let m = expect_invalid(with_hold("duration: 60.0"), "hold.duration");
    assert!(m.contains("36000") && m.contains("MAX_HOLD_STEPS"), "{m}");
    let at_limit = limits::MAX_HOLD_STEPS / 10;
    with_hold(&format!("duration: {}", at_limit as f32 / 60.0)).expect("at the limit");
    let r = parse_edited(
        // A file without the bonus (the reference boxes have one).
        "single_arm_hexagon.ron",
        "timeout: -100.0,            // 35",
        "timeout: -100.0, quality_bonus: NaN, // 35",
    );
    expect_invalid(r, "rewards.quality_bonus");
    // The squeeze and the goal condition.
    expect_invalid(with_hold("squeeze: -0.1"), "hold.squeeze");
    expect_invalid(with_hold("squeeze_time: NaN"), "hold.squeeze_time");
    let m = expect_invalid(with_hold("squeeze_time: 1000.0"), "hold.squeeze_time");
    assert!(m.contains("MAX_HOLD_STEPS"), "{m}");
    let sc = with_hold("squeeze: 0.3, squeeze_time: 0.1, goal: Held").expect("valid");
    assert_eq!(sc.hold.goal, wholearm::scenario::GoalCondition::Held);
    assert!(matches!(
        with_hold("goal: Lifted"),
        Err(ScenarioError::Syntax { .. })
    ));
    let r = parse_edited(
        "single_arm_small_box.ron",
        "timeout: -100.0,            // 35",
        "timeout: -100.0, dropped: Some(inf), // 35",
    );
    expect_invalid(r, "rewards.dropped");
}
