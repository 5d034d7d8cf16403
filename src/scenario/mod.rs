//! Scenario files: one RON file fully describes a grasping problem.
//!
//! A scenario names the robot, the object, the physics, the control law, the reward
//! table, the state features, the test region, the training start states and the
//! learner. Every numeric field is documented with its unit and default in
//! `scenarios/README.md`; geometry (robot and object) is required, the rest falls back
//! to the defaults of the reference problem.
//!
//! [`Scenario::load`] parses and validates; nothing runs on a scenario that did not pass
//! [`Scenario::validate`].

mod field;
mod geometry;
mod learner;
pub mod limits;
mod overrides;
mod validate;

use std::f32::consts::PI;
use std::path::Path;

use serde::{Deserialize, Serialize};

pub use crate::learner::{Epsilon, FeatureKind, SarsaConfig, TraceKind};
pub use field::FieldError;
pub use geometry::{
    object_parts, object_parts_or_dot, object_props, part_centres, ObjectPart, ObjectProps,
};
pub use learner::{LearnerSpec, TrainingCase};
pub use overrides::{parse_epsilon, LearnerOverrides};
pub(crate) use validate::MAX_LINKS;
pub use validate::{hold_steps, io_reason, ScenarioError};

/// A whole grasping problem, as read from a `.ron` file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used for default output folders. Required.
    pub name: String,
    /// Torso, shoulders, links, motors and which arms move. Required.
    pub robot: RobotSpec,
    /// The object to grasp. Required.
    pub object: ObjectSpec,
    /// Physics engine parameters.
    #[serde(default)]
    pub physics: PhysicsSpec,
    /// Action semantics and episode limits.
    #[serde(default)]
    pub control: ControlSpec,
    /// The reward table.
    #[serde(default)]
    pub rewards: RewardSpec,
    /// Bounds of the state features.
    #[serde(default)]
    pub features: FeatureSpec,
    /// The 10 × 10 evaluation grid. Required.
    pub test_region: TestRegion,
    /// Training start states. Required.
    pub training: TrainingSpec,
    /// Learner parameters (SARSA(λ)).
    #[serde(default)]
    pub learner: LearnerSpec,
    /// The post-grasp hold test of goal states.
    #[serde(default)]
    pub hold: HoldSpec,
    /// Uncertainty of the simulated world (all off by default).
    #[serde(default)]
    pub noise: NoiseSpec,
}

/// Which arms the policy moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ActiveArms {
    /// The right arm moves; the left arm holds its zero pose.
    Right,
    /// Both arms move.
    Both,
}

/// The robot: a static torso and two serial arms of capsule links.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Torso box centre in the torso frame, m. Reference: (0, -0.10).
    pub torso_center: [f32; 2],
    /// Torso box half-extents, m. Reference: (0.20, 0.10).
    pub torso_half_extents: [f32; 2],
    /// Right shoulder joint position, m; the left shoulder is its mirror in x = 0.
    /// Reference: (0.188, 0).
    pub shoulder: [f32; 2],
    /// Links from shoulder to fingertip, identical for both arms (the left arm is the
    /// mirror image of the right). Reference: three links.
    pub links: Vec<LinkSpec>,
    /// Which arms the policy moves.
    pub active_arms: ActiveArms,
    /// With both arms active: one triple of deltas drives both arms (mirrored), so the
    /// action count stays 3^links. Ignored with `Right`.
    #[serde(default = "yes")]
    pub mirrored: bool,
}

fn yes() -> bool {
    true
}

/// One capsule link and the motorised revolute joint at its proximal end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// Joint-to-joint length, m (the capsule's segment; radius added around it).
    pub length: f32,
    /// Capsule radius, m.
    pub radius: f32,
    /// Mass, kg.
    pub mass: f32,
    /// Joint limits [lower, upper], rad, in the "hugging positive" convention.
    pub limits: [f32; 2],
    /// Motor stiffness Kp, N·m/rad.
    pub kp: f32,
    /// Motor damping Kd, N·m·s/rad.
    pub kd: f32,
    /// Motor torque limit τ_max, N·m.
    pub torque_max: f32,
}

/// The object on the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Its outline.
    pub shape: Shape,
    /// Mass, kg.
    pub mass: f32,
}

/// An object outline, in the object's own frame (origin = the pose the state reports).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Shape {
    /// Axis-aligned box, half-extents in m.
    Box {
        /// Half-extents (hx, hy), m.
        half_extents: [f32; 2],
    },
    /// Disc of the given radius, m.
    Circle {
        /// Radius, m.
        radius: f32,
    },
    /// Convex polygon, vertices counter-clockwise, m.
    Polygon {
        /// Vertices in counter-clockwise order, m.
        vertices: Vec<[f32; 2]>,
    },
    /// A (possibly non-convex) outline made of convex parts.
    Compound {
        /// The convex parts; they may overlap.
        parts: Vec<ConvexPart>,
    },
}

/// A convex piece of a compound object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ConvexPart {
    /// A box of the given half-extents centred at `center`, m.
    Box {
        /// Centre in the object frame, m.
        center: [f32; 2],
        /// Half-extents, m.
        half_extents: [f32; 2],
    },
    /// A convex polygon, vertices counter-clockwise, m.
    Polygon {
        /// Vertices in counter-clockwise order, m.
        vertices: Vec<[f32; 2]>,
    },
}

/// Physics engine parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsSpec {
    /// Physics time step, s. Default 1/60.
    pub dt: f32,
    /// Solver iterations per step. Default 4.
    pub solver_iterations: usize,
    /// Table–object Coulomb friction coefficient. Default 0.5.
    pub mu_table: f32,
    /// Robot–object friction coefficient (physics and closure test). Default 0.3.
    pub mu_robot: f32,
    /// Gravity for the top-down table friction, m/s². Default 9.81.
    pub gravity: f32,
    /// Two shapes are in contact when their distance is at most this, m. Default 0.005.
    pub contact_tolerance: f32,
    /// Distance between packed environments in one physics world, m. Default 10.
    pub env_spacing: f32,
}

impl Default for PhysicsSpec {
    fn default() -> Self {
        Self {
            dt: 1.0 / 60.0,
            solver_iterations: 4,
            mu_table: 0.5,
            mu_robot: 0.3,
            gravity: 9.81,
            contact_tolerance: 0.005,
            env_spacing: 10.0,
        }
    }
}

/// Action semantics and episode limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlSpec {
    /// Joint increment Δ per action, rad. Default 0.1.
    pub delta: f32,
    /// An action ends when every active joint is this close to its target, rad.
    /// Default 0.033.
    pub joint_tolerance: f32,
    /// An action ends after at most this many physics steps. Default 60.
    pub step_cap: u32,
    /// An episode times out after this many actions without a terminal state. Default 35.
    pub action_cap: u32,
    /// What a time-out is: a failure state (the thesis, §4.1.2) or a time limit.
    /// Default `Failure`.
    pub timeout: TimeoutMode,
}

/// What running out of actions means for the MDP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum TimeoutMode {
    /// A terminal failure state with the reward `rewards.timeout` (the thesis: failure
    /// mode 1, −100). The batch API reports `terminated`.
    #[default]
    Failure,
    /// A time limit: not a state of the MDP. The last transition gets its contact
    /// reward and the learner bootstraps from the state reached; the batch API reports
    /// `truncated`. Evaluation still scores the time-out with `rewards.timeout`.
    Truncate,
}

impl Default for ControlSpec {
    fn default() -> Self {
        Self {
            delta: 0.1,
            joint_tolerance: 0.033,
            step_cap: 60,
            action_cap: 35,
            timeout: TimeoutMode::Failure,
        }
    }
}

/// The reward table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardSpec {
    /// Force closure reached (terminal). Default 10.0.
    pub goal: f32,
    /// Object centre farther from the origin than the arm's reach (terminal). Default -100.
    pub too_far: f32,
    /// A right-arm link touches a left-arm link (terminal). Default -100.
    pub arms_touch: f32,
    /// Two or more robot–object contact points, no closure. Default -0.25.
    pub multi_contact: f32,
    /// Exactly one robot–object contact point. Default -0.5.
    pub one_contact: f32,
    /// No contact. Default -1.0.
    pub no_contact: f32,
    /// `control.action_cap` actions without a terminal state (a failure state with
    /// `control.timeout: Failure`; the score of a time-out in evaluation either way).
    /// Default -100.
    pub timeout: f32,
    /// Shaped goal reward: a goal state earns `goal + quality_bonus × ε`, ε its
    /// Ferrari–Canny grasp quality ([`crate::grasp::quality`]). Default 0 (off).
    pub quality_bonus: f32,
    /// The reward of a goal whose grasp fails the hold test (`hold`): closure reached,
    /// but the object would drop. `None` (the default): a goal earns `goal` whether it
    /// holds or not, and training episodes skip the hold test. With a value, every
    /// goal of training and evaluation runs the squeeze and the hold test before its
    /// reward is known, and only a grasp that holds earns `goal`.
    pub dropped: Option<f32>,
}

impl Default for RewardSpec {
    fn default() -> Self {
        Self {
            goal: 10.0,
            too_far: -100.0,
            arms_touch: -100.0,
            multi_contact: -0.25,
            one_contact: -0.5,
            no_contact: -1.0,
            timeout: -100.0,
            quality_bonus: 0.0,
            dropped: None,
        }
    }
}

/// What follows a goal state: the squeeze, then the post-grasp hold test, the
/// simulator's analogue of lifting the object. First the motors drive on past contact
/// for `squeeze_time`, as a gripper closes: every driven joint's target moves ahead of
/// its angle by `squeeze × τ_max / Kp` in the hugging direction, so that a blocked joint
/// presses with `squeeze` of its torque limit. From the squeezed grasp, with the motors
/// holding those targets and the table's friction gone, a constant disturbance acts on
/// the object for `duration` — a force of `force_scale × m·g` in each of `directions`
/// directions in turn, then a torque of `torque_scale × m·g·r` (r the radius of
/// gyration) each way — every run starting afresh from the squeezed grasp. The grasp
/// holds when under every disturbance the object's centre of mass stays within
/// `max_displacement` of where it was and the object turns less than `max_rotation`.
/// Both run in the env's own world, as part of the episode ([`crate::sim::hold`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HoldSpec {
    /// Run the test on every goal of an evaluation (`eval`, a training run's last
    /// evaluation; not training episodes or the learning curve). Default true.
    pub enabled: bool,
    /// Force directions, evenly spaced from +x counter-clockwise. Default 8.
    pub directions: u32,
    /// Force magnitude in units of the object's weight m·g. Default 1.
    pub force_scale: f32,
    /// Torque magnitude in units of m·g·r. Default 1.
    pub torque_scale: f32,
    /// How long each disturbance acts, s (rounded to whole physics steps). Default 0.5.
    pub duration: f32,
    /// Largest displacement of the centre of mass that still holds, m. Default 0.02.
    pub max_displacement: f32,
    /// Largest turn of the object that still holds, rad. Default 0.1.
    pub max_rotation: f32,
    /// Keep the table's friction on the object during the test. Default false: the
    /// object is lifted, the contacts alone carry the load.
    pub table_friction: bool,
    /// How hard the motors press after closure, as a fraction of each joint's torque
    /// limit (the target lead `squeeze × τ_max / Kp`, within the joint limits). Default 0:
    /// the motors hold the last action's targets.
    pub squeeze: f32,
    /// How long the squeeze lasts before the test, s (rounded to whole physics steps, at
    /// least one). Default 0.25.
    pub squeeze_time: f32,
    /// What ends an episode as a goal. `Closure` (the default, the thesis's MDP): the
    /// first decision in force closure, its grasp then judged. `Held`: a decision in
    /// force closure whose grasp passes the hold test; a closure that does not hold is
    /// an ordinary step (rewarded `rewards.dropped`, or the contact reward without it)
    /// and the episode goes on from the squeezed grasp.
    pub goal: GoalCondition,
}

/// What ends an episode as a goal (`hold.goal`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum GoalCondition {
    /// The first decision in force closure.
    #[default]
    Closure,
    /// A decision in force closure whose grasp holds.
    Held,
}

impl Scenario {
    /// Whether goals are judged (squeezed and hold-tested in the episode) in a run whose
    /// episodes are `reported` one by one (an evaluation's records) or not (training
    /// passes, the learning curve's evaluations): always with `hold.enabled` when the
    /// reward or the episode depends on the verdict (`rewards.dropped`, `hold.goal:
    /// Held`), else only when reported.
    pub fn judges(&self, reported: bool) -> bool {
        self.hold.enabled
            && (reported || self.rewards.dropped.is_some() || self.hold.goal == GoalCondition::Held)
    }
}

impl Default for HoldSpec {
    fn default() -> Self {
        Self {
            enabled: true,
            directions: 8,
            force_scale: 1.0,
            torque_scale: 1.0,
            duration: 0.5,
            max_displacement: 0.02,
            max_rotation: 0.1,
            table_friction: false,
            squeeze: 0.0,
            squeeze_time: 0.25,
            goal: GoalCondition::Closure,
        }
    }
}

/// Uncertainty of the simulated world, every part off by default. Every draw comes from
/// the env's own seeded random stream (the stream the random policy and ε-greedy
/// exploration draw from), so a run with noise still repeats exactly at any thread
/// count; with everything off nothing is drawn and results are those of a scenario
/// without the section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSpec {
    /// σ of the object's start pose `[x (m), y (m), θ (rad)]`: a Gaussian offset drawn at
    /// every episode start, truncated at 2σ (validation checks that every start, moved
    /// by up to 2σ, is still clear of the robot). Default `[0, 0, 0]`.
    pub start: [f32; 3],
    /// Table–object friction of each episode: `physics.mu_table` times a factor uniform
    /// in `[lo, hi]`. Default `None` (the nominal value).
    pub mu_table_scale: Option<[f32; 2]>,
    /// Robot–object friction of each episode (every contact of the robot, in the
    /// physics): `physics.mu_robot` times a factor uniform in `[lo, hi]`. The closure
    /// test and ε keep the nominal `physics.mu_robot`: they are the robot's model of its
    /// grasp. Default `None`.
    pub mu_robot_scale: Option<[f32; 2]>,
    /// Object mass of each episode: `object.mass` times a factor uniform in `[lo, hi]`
    /// (the density scales, the shape stays; the hold test's load follows). Default
    /// `None`.
    pub mass_scale: Option<[f32; 2]>,
    /// σ of a Gaussian perturbation of each driven joint's target at every action, rad
    /// (the target is then clamped to the joint's limits). Default 0.
    pub actuator: f32,
    /// σ of Gaussian noise on the state the policy sees, per state dimension in the
    /// state's order (joint angles, x, y, θ, time left); one value applies to every
    /// dimension; empty: none. The physics, rewards and records keep the true state.
    /// Default `[]`.
    pub observation: Vec<f32>,
}

impl NoiseSpec {
    /// True when no part of the section draws anything.
    pub fn is_off(&self) -> bool {
        self.start == [0.0; 3]
            && self.mu_table_scale.is_none()
            && self.mu_robot_scale.is_none()
            && self.mass_scale.is_none()
            && self.actuator == 0.0
            && self.observation.iter().all(|&s| s == 0.0)
    }

    /// True when episodes draw their friction or mass (the colliders then change per
    /// episode).
    pub fn draws_physics(&self) -> bool {
        self.mu_robot_scale.is_some() || self.mass_scale.is_some()
    }

    /// σ of the observation noise on state dimension `k`.
    pub fn observation_sigma(&self, k: usize) -> f32 {
        match self.observation.as_slice() {
            [] => 0.0,
            [one] => *one,
            many => many.get(k).copied().unwrap_or(0.0),
        }
    }
}

/// Bounds of the state features (tile coding and RBF centres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeatureSpec {
    /// Object x bounds [lo, hi], m. Default [-0.45, 0.45].
    pub x: [f32; 2],
    /// Object y bounds [lo, hi], m. Default [0.0, 0.9].
    pub y: [f32; 2],
    /// Orientation period, rad: θ is wrapped into [0, period). `None` drops the
    /// orientation feature (a circle). Default 2π.
    pub theta_period: Option<f32>,
    /// Append the share of the action budget still left, 1 − actions/action_cap in
    /// [0, 1], to the state (the clock a time-out depends on). Default false.
    pub time_left: bool,
}

impl Default for FeatureSpec {
    fn default() -> Self {
        Self {
            x: [-0.45, 0.45],
            y: [0.0, 0.9],
            theta_period: Some(2.0 * PI),
            time_left: false,
        }
    }
}

/// The evaluation grid: `grid × grid` points evenly spaced over a square, corners included.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TestRegion {
    /// Centre of the square, m.
    pub center: [f32; 2],
    /// Side of the square, m. Default 0.254.
    #[serde(default = "default_region_size")]
    pub size: f32,
    /// Points per side. Default 10.
    #[serde(default = "default_region_grid")]
    pub grid: usize,
    /// Object orientation at every start, rad. Default 0.
    #[serde(default)]
    pub rotation: f32,
}

fn default_region_size() -> f32 {
    0.254
}
fn default_region_grid() -> usize {
    10
}

impl TestRegion {
    /// The test points, row by row (y outer, x inner), m.
    pub fn points(&self) -> Vec<[f32; 2]> {
        let n = self.grid;
        let step = if n > 1 {
            self.size / (n - 1) as f32
        } else {
            0.0
        };
        let x0 = self.center[0] - 0.5 * self.size * (n > 1) as u8 as f32;
        let y0 = self.center[1] - 0.5 * self.size * (n > 1) as u8 as f32;
        let mut out = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                out.push([x0 + step * i as f32, y0 + step * j as f32]);
            }
        }
        out
    }

    /// The starts of an evaluation over the test points with the object at `rotation`,
    /// rad: `[x, y, rotation]` in [`TestRegion::points`] order.
    pub fn starts(&self, rotation: f32) -> Vec<[f32; 3]> {
        self.points()
            .into_iter()
            .map(|p| [p[0], p[1], rotation])
            .collect()
    }
}

/// Training start states: object positions (orientation = the test region's rotation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingSpec {
    /// The single training case (the region centre in the thesis), m.
    pub single: Vec<[f32; 2]>,
    /// The multiple training case (six points in the thesis), m.
    pub multiple: Vec<[f32; 2]>,
    /// The region case: episodes per pass, each from a start drawn uniformly over the
    /// test region's square (from the run's seed; a fresh draw every pass). Default 36.
    #[serde(default = "default_region_starts")]
    pub region: usize,
    /// Object orientations of the training starts, rad: start k of pass p (of every
    /// case) turned to `rotations[(k + p) mod len]`, so each start meets every
    /// orientation in turn and a pass keeps its episode count. Default `[]`: the test
    /// region's `rotation`.
    #[serde(default)]
    pub rotations: Vec<f32>,
}

fn default_region_starts() -> usize {
    36
}

/// The folder of the scenarios bundled with the core crate (`scenarios/` beside its
/// `Cargo.toml`, as built).
pub const BUNDLED_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios");

impl Scenario {
    /// Loads the bundled scenario `file` (e.g. `"dual_arm_large_box.ron"`) from
    /// [`BUNDLED_DIR`].
    pub fn bundled(file: &str) -> Result<Scenario, ScenarioError> {
        Scenario::load(Path::new(BUNDLED_DIR).join(file))
    }

    /// Reads, parses and validates a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|error| ScenarioError::Io {
            file: path.to_path_buf(),
            error,
        })?;
        Self::from_ron_str(&text, path)
    }

    /// Parses and validates scenario text; `file` names it in errors.
    pub fn from_ron_str(text: &str, file: &Path) -> Result<Scenario, ScenarioError> {
        let scenario: Scenario = ron::from_str(text).map_err(|e| ScenarioError::Syntax {
            file: file.to_path_buf(),
            line: e.span.start.line,
            column: e.span.start.col,
            reason: e.code.to_string(),
        })?;
        scenario
            .validate()
            .map_err(|FieldError { field, reason }| ScenarioError::Invalid {
                file: file.to_path_buf(),
                field,
                reason,
            })?;
        Ok(scenario)
    }

    /// The scenario with its `noise` section replaced: `None` turns the noise off, a
    /// path reads a noise file (a RON `NoiseSpec`, as the section is written in a
    /// scenario; `scenarios/noise/` has examples). The result is validated; errors name
    /// the noise file or the scenario `file` with the field.
    pub fn with_noise(&self, noise: Option<&Path>, file: &Path) -> Result<Scenario, ScenarioError> {
        let mut sc = self.clone();
        sc.noise = match noise {
            None => NoiseSpec::default(),
            Some(path) => {
                let text = std::fs::read_to_string(path).map_err(|error| ScenarioError::Io {
                    file: path.to_path_buf(),
                    error,
                })?;
                ron::from_str(&text).map_err(|e| ScenarioError::Syntax {
                    file: path.to_path_buf(),
                    line: e.span.start.line,
                    column: e.span.start.col,
                    reason: e.code.to_string(),
                })?
            }
        };
        sc.validate()
            .map_err(|FieldError { field, reason }| ScenarioError::Invalid {
                file: noise.unwrap_or(file).to_path_buf(),
                field,
                reason,
            })?;
        Ok(sc)
    }

    /// The scenario as RON text (what `train` writes as the resolved configuration).
    pub fn to_ron_string(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .expect("a validated scenario always serialises")
    }

    /// Arm reach: the sum of the link lengths, m.
    pub fn reach(&self) -> f32 {
        self.robot.links.iter().map(|l| l.length).sum()
    }

    /// Number of joints the policy drives independently (3 for both reference problems).
    pub fn driven_joints(&self) -> usize {
        let n = self.robot.links.len();
        match (self.robot.active_arms, self.robot.mirrored) {
            (ActiveArms::Both, false) => 2 * n,
            _ => n,
        }
    }

    /// Number of actions: 3^driven joints.
    pub fn action_count(&self) -> usize {
        3usize.pow(self.driven_joints() as u32)
    }

    /// Dimension of the state vector: active joint angles, then x, y and (unless the
    /// period is `None`) θ.
    pub fn state_dim(&self) -> usize {
        let arms = match self.robot.active_arms {
            ActiveArms::Right => 1,
            ActiveArms::Both => 2,
        };
        arms * self.robot.links.len()
            + 2
            + self.features.theta_period.is_some() as usize
            + self.features.time_left as usize
    }

    /// Lower and upper bound of every state dimension, in state order.
    pub fn state_bounds(&self) -> Vec<[f32; 2]> {
        let arms = match self.robot.active_arms {
            ActiveArms::Right => 1,
            ActiveArms::Both => 2,
        };
        let mut b = Vec::with_capacity(self.state_dim());
        for _ in 0..arms {
            for l in &self.robot.links {
                b.push(l.limits);
            }
        }
        b.push(self.features.x);
        b.push(self.features.y);
        if let Some(p) = self.features.theta_period {
            b.push([0.0, p]);
        }
        if self.features.time_left {
            b.push([0.0, 1.0]);
        }
        b
    }

    /// Listed start positions of a training case (empty for `Region`, whose starts are
    /// drawn per pass: see [`crate::run::train::pass_starts`]).
    pub fn training_starts(&self, case: TrainingCase) -> &[[f32; 2]] {
        match case {
            TrainingCase::Single => &self.training.single,
            TrainingCase::Multiple => &self.training.multiple,
            TrainingCase::Region => &[],
        }
    }
}

/// Where a scenario came from, for error messages and output folders.
pub fn scenario_stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scenario".into())
}
