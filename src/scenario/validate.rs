//! Validation of a parsed scenario: every check names the field and the reason.
//!
//! [`Scenario::validate`] runs the checks in file order (robot, object, physics, control,
//! rewards, features, test region, training, learner), then the checks that need several
//! sections at once (the arms clear of each other, the scene inside its packing cell, every
//! start state within reach and clear of the robot). It stops at the first problem.

use std::f64::consts::TAU;
use std::path::PathBuf;

use parry2d::math::{Pose, Vector};
use parry2d::query;
use parry2d::shape::{Capsule, Cuboid, Shape as ParryShape};

use super::limits::{
    learner_size, shorten, MAX_DT, MAX_HOLD_DIRECTIONS, MAX_HOLD_STEPS, MAX_LEARNER_ENVS,
    MAX_NAME_CHARS, MAX_OBJECT_PARTS, MAX_PASSES, MAX_REGION_STARTS, MAX_SOLVER_ITERATIONS,
    MAX_TEST_GRID, MAX_TILINGS, MAX_TRAINING_EPISODES, MIN_DT,
};
use super::{
    ControlSpec, ConvexPart, Epsilon, FeatureSpec, FieldError, HoldSpec, LearnerSpec, LinkSpec,
    NoiseSpec, ObjectSpec, PhysicsSpec, RewardSpec, RobotSpec, Scenario, Shape, TestRegion,
    TrainingCase, TrainingSpec,
};

/// Why a scenario file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {}", io_reason(error))]
    Io {
        /// The file.
        file: PathBuf,
        /// The I/O error (its text is part of this error's message, so it is not also
        /// reported as the source: printers of error chains would repeat it).
        error: std::io::Error,
    },
    /// The file is not valid RON for a scenario (syntax, unknown or missing field).
    #[error("{file}:{line}:{column}: {reason}")]
    Syntax {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the parser said.
        reason: String,
    },
    /// The file parsed but describes an impossible problem.
    #[error("{file}: field `{field}`: {reason}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted path of the offending field, e.g. `robot.links[1].mass`.
        field: String,
        /// Why it is refused.
        reason: String,
    },
}

/// An I/O error in words ("no such file", "permission denied") for messages that name
/// the file themselves.
pub fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        std::io::ErrorKind::IsADirectory => "is a folder, not a file".into(),
        _ => e.to_string(),
    }
}

/// The first problem found: dotted field path and reason.
type Problem = FieldError;
/// The outcome of one check.
type Check = Result<(), Problem>;

/// Most links an arm may have (3^4 = 81 actions per arm).
pub(crate) const MAX_LINKS: usize = 4;
/// Smallest sine of the turn at a polygon vertex: below it the vertex counts as collinear.
const MIN_TURN_SINE: f64 = 1e-6;
/// Penetration depth below which two shapes count as touching, not overlapping, m.
const TOUCH_SLACK: f32 = 1e-6;

impl Scenario {
    /// Checks every field; returns the dotted field path and the reason of the first
    /// problem found.
    pub fn validate(&self) -> Result<(), FieldError> {
        check_name(&self.name)?;
        check_robot(&self.robot)?;
        check_object(&self.object)?;
        check_physics(&self.physics)?;
        check_control(&self.control)?;
        check_delta(self)?;
        check_rewards(&self.rewards)?;
        check_features(&self.features)?;
        check_test_region(&self.test_region)?;
        check_training(&self.training)?;
        check_learner(&self.learner)?;
        check_hold(&self.hold, self.physics.dt)?;
        check_noise(&self.noise, self.state_dim())?;
        check_learner_size(self)?;
        check_training_length(self)?;
        check_arms_apart(self)?;
        check_packing(self)?;
        check_starts(self)?;
        check_training_rotations(self)?;
        check_noisy_starts(self)
    }

    /// Whether the object can start at `start` (x, y, θ in the torso frame): within the
    /// arm's reach and clear of the robot at its zero pose, the test every start of the
    /// file passes; the reason otherwise.
    pub fn check_start_pose(&self, start: [f32; 3]) -> Result<(), String> {
        if !start.iter().all(|v| v.is_finite()) {
            return Err("the pose must be finite".into());
        }
        let object = object_parts(&self.object.shape).map_err(|e| e.to_string())?;
        let robot = robot_parts(&self.robot);
        let mut s = self.clone();
        s.test_region.rotation = start[2];
        check_start(&s, &object, &robot, [start[0], start[1]])
    }
}

// ---------------------------------------------------------------------------------------
// Scalar helpers

fn refuse(field: impl Into<String>, reason: impl Into<String>) -> Check {
    Err(FieldError::new(field, reason))
}

/// `Ok` if `ok`, else the field and the reason (built only when needed).
fn ensure(ok: bool, field: &str, reason: impl FnOnce() -> String) -> Check {
    if ok {
        Ok(())
    } else {
        refuse(field, reason())
    }
}

fn finite(field: &str, value: f32) -> Check {
    ensure(value.is_finite(), field, || {
        format!("{value} is not a finite number")
    })
}

fn positive(field: &str, value: f32) -> Check {
    finite(field, value)?;
    ensure(value > 0.0, field, || format!("must be > 0, got {value}"))
}

fn non_negative(field: &str, value: f32) -> Check {
    finite(field, value)?;
    ensure(value >= 0.0, field, || format!("must be ≥ 0, got {value}"))
}

fn in_unit_interval(field: &str, value: f32) -> Check {
    finite(field, value)?;
    ensure((0.0..=1.0).contains(&value), field, || {
        format!("must lie in [0, 1], got {value}")
    })
}

fn at_least(field: &str, value: u64, min: u64) -> Check {
    ensure(value >= min, field, || {
        format!("must be ≥ {min}, got {value}")
    })
}

/// Both components finite; `names` says what they are ("x", "y" or "lower", "upper").
fn finite_pair(field: &str, pair: [f32; 2], names: [&str; 2]) -> Check {
    for (value, name) in pair.into_iter().zip(names) {
        if !value.is_finite() {
            return refuse(field, format!("{name} = {value} is not a finite number"));
        }
    }
    Ok(())
}

fn positive_pair(field: &str, pair: [f32; 2], names: [&str; 2]) -> Check {
    finite_pair(field, pair, names)?;
    for (value, name) in pair.into_iter().zip(names) {
        if value <= 0.0 {
            return refuse(field, format!("{name} must be > 0, got {value}"));
        }
    }
    Ok(())
}

/// A [lo, hi] interval with lo < hi.
fn increasing(field: &str, bounds: [f32; 2], names: [&str; 2]) -> Check {
    finite_pair(field, bounds, names)?;
    let ([lo, hi], [lo_name, hi_name]) = (bounds, names);
    ensure(lo < hi, field, || {
        format!("{lo_name} = {lo} must be below {hi_name} = {hi}")
    })
}

const XY: [&str; 2] = ["x", "y"];

// ---------------------------------------------------------------------------------------
// Sections

fn check_name(name: &str) -> Check {
    let chars = name.chars().count();
    ensure(chars <= MAX_NAME_CHARS, "name", || {
        format!(
            "`{}` is longer than {MAX_NAME_CHARS} characters (MAX_NAME_CHARS)",
            shorten(name, 40)
        )
    })?;
    ensure(!name.trim().is_empty(), "name", || {
        "must not be empty (it names the output folder)".into()
    })?;
    ensure(!name.contains(['/', '\\']), "name", || {
        "must not contain a path separator".into()
    })
}

fn check_robot(robot: &RobotSpec) -> Check {
    finite_pair("robot.torso_center", robot.torso_center, XY)?;
    positive_pair("robot.torso_half_extents", robot.torso_half_extents, XY)?;
    finite_pair("robot.shoulder", robot.shoulder, XY)?;
    let sx = robot.shoulder[0];
    ensure(sx > 0.0, "robot.shoulder", || {
        format!("x must be > 0 (this is the right shoulder), got {sx}")
    })?;
    let n = robot.links.len();
    ensure((1..=MAX_LINKS).contains(&n), "robot.links", || {
        format!("an arm needs 1 to {MAX_LINKS} links (3^links actions), got {n}")
    })?;
    for (i, link) in robot.links.iter().enumerate() {
        check_link(&format!("robot.links[{i}]"), link)?;
    }
    Ok(())
}

/// The narrowest joint range of the robot, rad, and the link it belongs to.
fn narrowest_joint(robot: &RobotSpec) -> (usize, f32) {
    robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| (i, l.limits[1] - l.limits[0]))
        .fold((0, f32::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
}

fn check_link(at: &str, link: &LinkSpec) -> Check {
    positive(&format!("{at}.length"), link.length)?;
    positive(&format!("{at}.radius"), link.radius)?;
    positive(&format!("{at}.mass"), link.mass)?;
    let limits = format!("{at}.limits");
    increasing(&limits, link.limits, ["lower", "upper"])?;
    let [lower, upper] = link.limits;
    ensure(lower <= 0.0 && 0.0 <= upper, &limits, || {
        format!("[{lower}, {upper}] must contain 0 (every episode starts at the zero pose)")
    })?;
    positive(&format!("{at}.kp"), link.kp)?;
    non_negative(&format!("{at}.kd"), link.kd)?;
    positive(&format!("{at}.torque_max"), link.torque_max)
}

fn check_object(object: &ObjectSpec) -> Check {
    check_shape("object.shape", &object.shape)?;
    positive("object.mass", object.mass)
}

fn check_shape(at: &str, shape: &Shape) -> Check {
    match shape {
        Shape::Box { half_extents } => {
            positive_pair(&format!("{at}.half_extents"), *half_extents, XY)
        }
        Shape::Circle { radius } => positive(&format!("{at}.radius"), *radius),
        Shape::Polygon { vertices } => check_polygon(&format!("{at}.vertices"), vertices),
        Shape::Compound { parts } => {
            ensure(!parts.is_empty(), &format!("{at}.parts"), || {
                "a compound needs at least 1 part".into()
            })?;
            let n = parts.len();
            ensure(n <= MAX_OBJECT_PARTS, &format!("{at}.parts"), || {
                format!(
                    "{n} parts: at most {MAX_OBJECT_PARTS} (MAX_OBJECT_PARTS), so that the \
                     force-closure test sees every contact point (9 robot bodies × 2 points \
                     × {MAX_OBJECT_PARTS} parts = {} = MAX_CLOSURE_CONTACTS)",
                    crate::grasp::closure::MAX_CLOSURE_CONTACTS
                )
            })?;
            for (i, part) in parts.iter().enumerate() {
                check_part(&format!("{at}.parts[{i}]"), part)?;
            }
            Ok(())
        }
    }
}

fn check_part(at: &str, part: &ConvexPart) -> Check {
    match part {
        ConvexPart::Box {
            center,
            half_extents,
        } => {
            finite_pair(&format!("{at}.center"), *center, XY)?;
            positive_pair(&format!("{at}.half_extents"), *half_extents, XY)
        }
        ConvexPart::Polygon { vertices } => check_polygon(&format!("{at}.vertices"), vertices),
    }
}

/// At least 3 finite vertices, counter-clockwise, strictly convex, simple (turning once).
fn check_polygon(at: &str, vertices: &[[f32; 2]]) -> Check {
    let n = vertices.len();
    ensure(n >= 3, at, || {
        format!("a polygon needs at least 3 vertices, got {n}")
    })?;
    for (i, v) in vertices.iter().enumerate() {
        finite_pair(&format!("{at}[{i}]"), *v, XY)?;
    }
    let p: Vec<[f64; 2]> = vertices
        .iter()
        .map(|v| [f64::from(v[0]), f64::from(v[1])])
        .collect();
    let edges: Vec<[f64; 2]> = (0..n).map(|i| sub(p[(i + 1) % n], p[i])).collect();
    for (i, e) in edges.iter().enumerate() {
        ensure(norm(*e) > 0.0, at, || {
            format!("vertices {i} and {} coincide", (i + 1) % n)
        })?;
    }
    let area = 0.5 * (0..n).map(|i| cross(p[i], p[(i + 1) % n])).sum::<f64>();
    ensure(area != 0.0, at, || "the polygon has zero area".into())?;
    ensure(area > 0.0, at, || {
        format!("vertices run clockwise (signed area {area:.6} m²); list them counter-clockwise")
    })?;
    let mut turning = 0.0;
    for i in 0..n {
        let (e1, e2) = (edges[i], edges[(i + 1) % n]);
        let (turn, least) = (cross(e1, e2), MIN_TURN_SINE * norm(e1) * norm(e2));
        ensure(turn > least, at, || {
            let kind = if turn < -least {
                "a reflex (inward) corner"
            } else {
                "collinear with its neighbours"
            };
            format!(
                "not strictly convex: vertex {} is {kind}; split a non-convex outline into \
                 a Compound of convex parts",
                (i + 1) % n
            )
        })?;
        turning += turn.atan2(e1[0] * e2[0] + e1[1] * e2[1]);
    }
    ensure((turning - TAU).abs() < 1e-3, at, || {
        "the outline crosses itself (it winds around more than once)".into()
    })
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn check_physics(p: &PhysicsSpec) -> Check {
    positive("physics.dt", p.dt)?;
    let dt = p.dt;
    ensure(dt >= MIN_DT, "physics.dt", || {
        format!(
            "{dt} s is below {MIN_DT} s (MIN_DT): an action's simulated time step_cap × dt \
             shrinks with it and an episode's running time grows as 1/dt"
        )
    })?;
    ensure(dt <= MAX_DT, "physics.dt", || {
        format!(
            "{dt} s is above {MAX_DT} s (MAX_DT): the motors and contacts are stepped \
             explicitly, and links would move centimetres per step, through the object"
        )
    })?;
    at_least("physics.solver_iterations", p.solver_iterations as u64, 1)?;
    let iterations = p.solver_iterations;
    ensure(
        iterations <= MAX_SOLVER_ITERATIONS,
        "physics.solver_iterations",
        || {
            format!(
                "{iterations}: at most {MAX_SOLVER_ITERATIONS} (MAX_SOLVER_ITERATIONS); a step's \
                 time grows with the iterations (the default is 4)"
            )
        },
    )?;
    non_negative("physics.mu_table", p.mu_table)?;
    non_negative("physics.mu_robot", p.mu_robot)?;
    positive("physics.gravity", p.gravity)?;
    positive("physics.contact_tolerance", p.contact_tolerance)?;
    positive("physics.env_spacing", p.env_spacing)
}

fn check_control(c: &ControlSpec) -> Check {
    positive("control.delta", c.delta)?;
    positive("control.joint_tolerance", c.joint_tolerance)?;
    let (tolerance, delta) = (c.joint_tolerance, c.delta);
    ensure(tolerance < delta, "control.joint_tolerance", || {
        format!("{tolerance} must be below control.delta = {delta}, or actions end unmoved")
    })?;
    at_least("control.step_cap", u64::from(c.step_cap), 1)?;
    at_least("control.action_cap", u64::from(c.action_cap), 1)
}

/// Δ no wider than the narrowest joint range: a larger step would carry a joint from
/// one limit past the other, so every non-zero action would end clamped at a limit.
fn check_delta(s: &Scenario) -> Check {
    let (link, range) = narrowest_joint(&s.robot);
    let delta = s.control.delta;
    ensure(delta <= range, "control.delta", || {
        format!(
            "{delta} rad is wider than the joint range of robot.links[{link}] ({range} rad): \
             every action would end clamped at a joint limit"
        )
    })
}

fn check_rewards(r: &RewardSpec) -> Check {
    finite("rewards.goal", r.goal)?;
    finite("rewards.too_far", r.too_far)?;
    finite("rewards.arms_touch", r.arms_touch)?;
    finite("rewards.multi_contact", r.multi_contact)?;
    finite("rewards.one_contact", r.one_contact)?;
    finite("rewards.no_contact", r.no_contact)?;
    finite("rewards.timeout", r.timeout)?;
    finite("rewards.quality_bonus", r.quality_bonus)?;
    match r.dropped {
        Some(v) => finite("rewards.dropped", v),
        None => Ok(()),
    }
}

/// Physics steps of one hold-test run: `duration / dt` rounded, at least 1.
pub fn hold_steps(duration: f32, dt: f32) -> u64 {
    (f64::from(duration) / f64::from(dt)).round().max(1.0) as u64
}

/// The hold test's values, and its total steps within [`MAX_HOLD_STEPS`] (needs the
/// physics step, checked before).
fn check_hold(h: &HoldSpec, dt: f32) -> Check {
    let d = h.directions;
    ensure(
        (1..=MAX_HOLD_DIRECTIONS).contains(&d),
        "hold.directions",
        || format!("{d}: must lie in 1..={MAX_HOLD_DIRECTIONS} (MAX_HOLD_DIRECTIONS)"),
    )?;
    non_negative("hold.force_scale", h.force_scale)?;
    non_negative("hold.torque_scale", h.torque_scale)?;
    positive("hold.duration", h.duration)?;
    positive("hold.max_displacement", h.max_displacement)?;
    positive("hold.max_rotation", h.max_rotation)?;
    non_negative("hold.squeeze", h.squeeze)?;
    non_negative("hold.squeeze_time", h.squeeze_time)?;
    let per_run = hold_steps(h.duration, dt);
    let squeeze = hold_steps(h.squeeze_time, dt);
    ensure(squeeze <= MAX_HOLD_STEPS, "hold.squeeze_time", || {
        format!(
            "{} s is {squeeze} physics steps of {dt} s per goal state: at most {MAX_HOLD_STEPS} \
             (MAX_HOLD_STEPS)",
            h.squeeze_time
        )
    })?;
    let total = per_run.saturating_mul(u64::from(d) + 2);
    ensure(total <= MAX_HOLD_STEPS, "hold.duration", || {
        format!(
            "{} s is {per_run} physics steps of {dt} s, × ({d} directions + 2 torques) = \
             {total} steps per goal state: at most {MAX_HOLD_STEPS} (MAX_HOLD_STEPS)",
            h.duration
        )
    })
}

fn check_features(f: &FeatureSpec) -> Check {
    increasing("features.x", f.x, ["lo", "hi"])?;
    increasing("features.y", f.y, ["lo", "hi"])?;
    match f.theta_period {
        Some(period) => positive("features.theta_period", period),
        None => Ok(()),
    }
}

fn check_test_region(t: &TestRegion) -> Check {
    finite_pair("test_region.center", t.center, XY)?;
    positive("test_region.size", t.size)?;
    at_least("test_region.grid", t.grid as u64, 1)?;
    let grid = t.grid;
    ensure(grid <= MAX_TEST_GRID, "test_region.grid", || {
        format!(
            "{grid} points per side: at most {MAX_TEST_GRID} (MAX_TEST_GRID); an evaluation \
             runs all grid² points at once, about 130 KiB each ({grid}² points: {:.1} GB)",
            (grid as f64).powi(2) * 130.0 * 1024.0 / 1e9
        )
    })?;
    finite("test_region.rotation", t.rotation)
}

fn check_training(t: &TrainingSpec) -> Check {
    check_starts_listed("training.single", &t.single)?;
    check_starts_listed("training.multiple", &t.multiple)?;
    at_least("training.region", t.region as u64, 1)?;
    ensure(t.region <= MAX_REGION_STARTS, "training.region", || {
        format!(
            "{} episodes per pass is more than {MAX_REGION_STARTS} (a pass is one batch)",
            t.region
        )
    })
}

fn check_starts_listed(at: &str, starts: &[[f32; 2]]) -> Check {
    ensure(!starts.is_empty(), at, || {
        "needs at least 1 start position".into()
    })?;
    for (i, s) in starts.iter().enumerate() {
        finite_pair(&format!("{at}[{i}]"), *s, XY)?;
    }
    Ok(())
}

/// The learner's own values (the sizes that need the state dimension and the action
/// count are [`check_learner_size`]'s).
pub(super) fn check_learner(l: &LearnerSpec) -> Check {
    at_least("learner.tiles", l.tiles as u64, 1)?;
    at_least("learner.tilings", l.tilings as u64, 1)?;
    let tilings = l.tilings;
    ensure(tilings <= MAX_TILINGS, "learner.tilings", || {
        format!("{tilings} tilings: at most {MAX_TILINGS} (MAX_TILINGS)")
    })?;
    if let Some(size) = l.hash_size {
        at_least("learner.hash_size", size as u64, 1)?;
    }
    in_unit_interval("learner.gamma", l.gamma)?;
    in_unit_interval("learner.lambda", l.lambda)?;
    positive("learner.alpha", l.alpha)?;
    non_negative("learner.default_prior", l.default_prior)?;
    non_negative("learner.trace_prune", l.trace_prune)?;
    check_epsilon(&l.epsilon)?;
    at_least("learner.episodes", l.episodes as u64, 1)?;
    at_least("learner.envs", l.envs as u64, 1)?;
    let envs = l.envs;
    ensure(envs <= MAX_LEARNER_ENVS, "learner.envs", || {
        format!("{envs} envs per learner: at most {MAX_LEARNER_ENVS} (MAX_LEARNER_ENVS)")
    })?;
    let passes = l.episodes;
    ensure(passes <= MAX_PASSES, "learner.episodes", || {
        format!("{passes} passes: at most {MAX_PASSES} (MAX_PASSES)")
    })
}

fn check_epsilon(e: &Epsilon) -> Check {
    match e {
        Epsilon::InverseT => Ok(()),
        Epsilon::Constant(value) => in_unit_interval("learner.epsilon", *value),
        Epsilon::Linear {
            start,
            end,
            decisions,
        } => {
            in_unit_interval("learner.epsilon.start", *start)?;
            in_unit_interval("learner.epsilon.end", *end)?;
            at_least("learner.epsilon.decisions", *decisions, 1)
        }
    }
}

// ---------------------------------------------------------------------------------------
// Checks across sections

/// The learner's feature grid and weight table within [`super::limits`]
/// ([`learner_size`]: tile index in 64 bits, tilings, RBF centres, 4 GiB of weights).
fn check_learner_size(s: &Scenario) -> Check {
    let layout = s.learner.feature_layout(s.state_bounds());
    learner_size(&layout, s.action_count())
        .map(|_| ())
        .map_err(|e| FieldError::new(format!("learner.{}", e.field), e.reason))
}

/// Every training episode of a run is kept: passes × episodes per pass within
/// [`MAX_TRAINING_EPISODES`].
fn check_training_length(s: &Scenario) -> Check {
    let case = s.learner.case;
    let per_pass = match case {
        TrainingCase::Region => s.training.region,
        _ => s.training_starts(case).len(),
    };
    let total = (s.learner.episodes as u64).saturating_mul(per_pass as u64);
    ensure(total <= MAX_TRAINING_EPISODES, "learner.episodes", || {
        format!(
            "{} passes × {per_pass} episodes per pass (case {}) = {total} training episodes: \
             at most {MAX_TRAINING_EPISODES} (MAX_TRAINING_EPISODES; each is kept and written)",
            s.learner.episodes,
            case.name()
        )
    })
}

/// The two arms must not be in contact at the zero pose, or every episode starts with
/// the "arms touch" failure.
fn check_arms_apart(s: &Scenario) -> Check {
    let links = zero_pose_links(&s.robot);
    let (right, left) = links.split_at(s.robot.links.len());
    let tolerance = s.physics.contact_tolerance;
    for r in right {
        for l in left {
            let gap = query::distance(&r.pose, r.shape.as_ref(), &l.pose, l.shape.as_ref())
                .map_or(0.0, |d| d.distance);
            ensure(gap > tolerance, "robot.shoulder", || {
                format!(
                    "at the zero pose the {} and the {} are {gap:.4} m apart, within the \
                     contact tolerance {tolerance} m: every episode would start with the arms \
                     touching",
                    r.name, l.name
                )
            })?;
        }
    }
    Ok(())
}

/// Packed environments are `env_spacing` apart: each scene (robot at full stretch, object
/// anywhere within reach) must fit in a disc of half that spacing.
fn check_packing(s: &Scenario) -> Check {
    let [cx, cy] = s.robot.torso_center;
    let [hx, hy] = s.robot.torso_half_extents;
    let torso = (cx.abs() + hx).hypot(cy.abs() + hy);
    let widest = s.robot.links.iter().map(|l| l.radius).fold(0.0, f32::max);
    let arm = s.robot.shoulder[0].hypot(s.robot.shoulder[1]) + s.reach() + widest;
    let object = s.reach() + object_radius(&s.object.shape);
    let scene = torso.max(arm).max(object);
    let spacing = s.physics.env_spacing;
    ensure(spacing > 2.0 * scene, "physics.env_spacing", || {
        format!(
            "{spacing} m must exceed twice the scene radius {scene:.3} m, or packed \
             environments can collide"
        )
    })
}

/// Every start state (the test region's centre and points, the training starts) within
/// reach and clear of the robot at its zero pose.
fn check_starts(s: &Scenario) -> Check {
    let object = object_parts(&s.object.shape)?;
    let robot = robot_parts(&s.robot);
    let check = |field: &str, what: &str, [x, y]: [f32; 2]| -> Check {
        check_start(s, &object, &robot, [x, y])
            .map_err(|reason| FieldError::new(field, format!("{what} ({x:.4}, {y:.4}): {reason}")))
    };
    let region = &s.test_region;
    check("test_region.center", "the centre", region.center)?;
    for (k, p) in region.points().into_iter().enumerate() {
        let (row, column) = (k / region.grid, k % region.grid);
        check(
            "test_region",
            &format!("test point {k} (row {row}, column {column})"),
            p,
        )?;
    }
    for (name, starts) in [
        ("training.single", &s.training.single),
        ("training.multiple", &s.training.multiple),
    ] {
        for (i, p) in starts.iter().enumerate() {
            check(&format!("{name}[{i}]"), "the start", *p)?;
        }
    }
    Ok(())
}

/// The noise section's values: σs finite and non-negative, ranges ordered and
/// physical, one observation σ, or one per state dimension.
fn check_noise(n: &NoiseSpec, state_dim: usize) -> Check {
    for (k, axis) in ["x", "y", "theta"].iter().enumerate() {
        non_negative(&format!("noise.start.{axis}"), n.start[k])?;
    }
    for (field, range, positive_lo) in [
        ("noise.mu_table_scale", n.mu_table_scale, false),
        ("noise.mu_robot_scale", n.mu_robot_scale, false),
        ("noise.mass_scale", n.mass_scale, true),
    ] {
        let Some([lo, hi]) = range else { continue };
        non_negative(field, lo)?;
        finite(field, hi)?;
        ensure(lo <= hi, field, || {
            format!("[{lo}, {hi}]: lo must not exceed hi")
        })?;
        ensure(!positive_lo || lo > 0.0, field, || {
            format!("[{lo}, {hi}]: the mass factor must be > 0")
        })?;
    }
    non_negative("noise.actuator", n.actuator)?;
    let len = n.observation.len();
    ensure(len <= 1 || len == state_dim, "noise.observation", || {
        format!("{len} values: give one σ, or one per state dimension ({state_dim})")
    })?;
    for (k, &sigma) in n.observation.iter().enumerate() {
        non_negative(&format!("noise.observation[{k}]"), sigma)?;
    }
    Ok(())
}

/// Training rotations: finite, and every listed training start (for the region case,
/// every test point) clear of the robot at each of them.
fn check_training_rotations(s: &Scenario) -> Check {
    let rotations = &s.training.rotations;
    if rotations.is_empty() {
        return Ok(());
    }
    ensure(rotations.len() <= 64, "training.rotations", || {
        format!("{} rotations: at most 64", rotations.len())
    })?;
    for (i, &r) in rotations.iter().enumerate() {
        finite(&format!("training.rotations[{i}]"), r)?;
    }
    let object = object_parts(&s.object.shape)?;
    let robot = robot_parts(&s.robot);
    let starts = named_starts(s);
    for (i, &r) in rotations.iter().enumerate() {
        for (what, at) in &starts {
            check_start_turned(s, &object, &robot, *at, r).map_err(|reason| {
                FieldError::new(
                    format!("training.rotations[{i}]"),
                    format!("{what} turned to {r} rad: {reason}"),
                )
            })?;
        }
    }
    Ok(())
}

/// Every test point and listed training start (the region case's starts lie among the
/// test points), each with the name an error gives it.
fn named_starts(s: &Scenario) -> Vec<(String, [f32; 2])> {
    let mut starts: Vec<(String, [f32; 2])> = s
        .test_region
        .points()
        .into_iter()
        .enumerate()
        .map(|(k, p)| (format!("test point {k}"), p))
        .collect();
    for (name, list) in [
        ("training.single", &s.training.single),
        ("training.multiple", &s.training.multiple),
    ] {
        starts.extend(
            list.iter()
                .enumerate()
                .map(|(i, p)| (format!("{name}[{i}]"), *p)),
        );
    }
    starts
}

/// With start noise, every test point and listed training start moved by up to 2σ (the
/// truncation) in x, y and θ — the 8 corners of that box — is still a valid start.
fn check_noisy_starts(s: &Scenario) -> Check {
    let [sx, sy, st] = s.noise.start;
    if [sx, sy, st] == [0.0; 3] {
        return Ok(());
    }
    let object = object_parts(&s.object.shape)?;
    let robot = robot_parts(&s.robot);
    let starts = named_starts(s);
    let theta = s.test_region.rotation;
    for (what, [x, y]) in starts {
        for corner in 0..8 {
            let sign = |bit: usize| if corner >> bit & 1 == 1 { 2.0 } else { -2.0 };
            let at = [x + sign(0) * sx, y + sign(1) * sy];
            let turned = theta + sign(2) * st;
            check_start_turned(s, &object, &robot, at, turned).map_err(|reason| {
                FieldError::new(
                    "noise.start",
                    format!(
                        "{what} moved by 2σ to ({:.4}, {:.4}, {turned:.4}): {reason}",
                        at[0], at[1]
                    ),
                )
            })?;
        }
    }
    Ok(())
}

/// A convex shape placed in the torso frame (robot) or the object frame (object parts).
struct Placed {
    name: String,
    pose: Pose,
    shape: Box<dyn ParryShape>,
}

impl Placed {
    fn new(name: impl Into<String>, pose: Pose, shape: impl ParryShape) -> Self {
        let (name, shape) = (name.into(), Box::new(shape));
        Self { name, pose, shape }
    }
}

/// The object at `at` with the test region's rotation: within reach, overlapping nothing.
fn check_start(
    s: &Scenario,
    object: &[Placed],
    robot: &[Placed],
    at: [f32; 2],
) -> Result<(), String> {
    check_start_turned(s, object, robot, at, s.test_region.rotation)
}

/// [`check_start`] with the object turned by `theta`.
fn check_start_turned(
    s: &Scenario,
    object: &[Placed],
    robot: &[Placed],
    at: [f32; 2],
    theta: f32,
) -> Result<(), String> {
    let (dist, reach) = (at[0].hypot(at[1]), s.reach());
    if dist > reach {
        return Err(format!(
            "the object centre is {dist:.4} m from the origin, beyond the arm's reach {reach:.4} m"
        ));
    }
    let pose = Pose::new(Vector::new(at[0], at[1]), theta);
    for part in object {
        let placed = pose * part.pose;
        for body in robot {
            let depth = match query::contact(
                &placed,
                part.shape.as_ref(),
                &body.pose,
                body.shape.as_ref(),
                0.0,
            ) {
                Ok(Some(contact)) => -contact.dist,
                Ok(None) => 0.0,
                Err(_) => return Err("internal: unsupported shape pair in the overlap test".into()),
            };
            if depth > TOUCH_SLACK {
                return Err(format!(
                    "the object overlaps the {} at the robot's zero pose (by {depth:.4} m)",
                    body.name
                ));
            }
        }
    }
    Ok(())
}

/// The object's convex pieces in its own frame, as the physics builds them
/// ([`super::geometry::object_parts`]).
fn object_parts(shape: &Shape) -> Result<Vec<Placed>, Problem> {
    Ok(super::geometry::object_parts(shape)?
        .into_iter()
        .map(|p| Placed {
            name: p.name,
            pose: p.pose,
            shape: p.shape.clone_dyn(),
        })
        .collect())
}

fn cuboid(half_extents: [f32; 2]) -> Cuboid {
    Cuboid::new(Vector::new(half_extents[0], half_extents[1]))
}

/// The torso and every link of both arms at the zero pose, named for messages.
fn robot_parts(robot: &RobotSpec) -> Vec<Placed> {
    let [cx, cy] = robot.torso_center;
    let torso = Placed::new(
        "torso",
        Pose::translation(cx, cy),
        cuboid(robot.torso_half_extents),
    );
    std::iter::once(torso)
        .chain(zero_pose_links(robot))
        .collect()
}

/// Link capsules at the zero pose, right arm first (along +x from the right shoulder),
/// then the left arm (its mirror image in x = 0).
fn zero_pose_links(robot: &RobotSpec) -> Vec<Placed> {
    let [sx, sy] = robot.shoulder;
    let mut out = Vec::with_capacity(2 * robot.links.len());
    for (side, sign) in [("right", 1.0f32), ("left", -1.0)] {
        let mut x = sx;
        for (i, link) in robot.links.iter().enumerate() {
            let a = Vector::new(sign * x, sy);
            x += link.length;
            let b = Vector::new(sign * x, sy);
            let capsule = Capsule::new(a, b, link.radius);
            out.push(Placed::new(
                format!("{side} link {}", i + 1),
                Pose::identity(),
                capsule,
            ));
        }
    }
    out
}

/// Largest distance from the object's origin to its outline, m.
fn object_radius(shape: &Shape) -> f32 {
    let corner = |c: [f32; 2], h: [f32; 2]| (c[0].abs() + h[0]).hypot(c[1].abs() + h[1]);
    let farthest = |vs: &[[f32; 2]]| vs.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f32::max);
    match shape {
        Shape::Box { half_extents } => corner([0.0, 0.0], *half_extents),
        Shape::Circle { radius } => *radius,
        Shape::Polygon { vertices } => farthest(vertices),
        Shape::Compound { parts } => parts
            .iter()
            .map(|p| match p {
                ConvexPart::Box {
                    center,
                    half_extents,
                } => corner(*center, *half_extents),
                ConvexPart::Polygon { vertices } => farthest(vertices),
            })
            .fold(0.0, f32::max),
    }
}
