//! The simulator's verdict of a given state: for a robot loop, where the robot reports
//! its joint angles and the observed object pose and asks what the simulator makes of
//! that state (thesis §3.4), and for anyone who wants to inspect a state without
//! running an episode to it.
//!
//! A [`Probe`] holds a one-env world of its scenario. [`Probe::judge`] places the
//! robot at the given joint angles (each link where its joints put it) and the object
//! at the given pose, all at rest, runs rapier's collision detection only (no
//! dynamics: nothing moves) and reads the state with the pipeline's own functions: the
//! robot–object contacts within `physics.contact_tolerance` ([`fill_contacts`]), the
//! force-closure test of them about the object's centre of mass, whether the arms
//! touch, the object's distance against the reach, the reward and terminal status of
//! the scenario's reward table ([`classify`]), the Ferrari–Canny ε of a grasp in
//! closure, and the learner's state vector.
//!
//! The state is checked first ([`check_joints`], [`check_object`]); a state the
//! simulator cannot take — a joint beyond its limits, a non-finite value, an object
//! overlapping the robot — is a [`FieldError`] naming the field.

use glam::Vec2;
use rapier2d::prelude::CollisionPipeline;
use serde::Serialize;

use crate::front::scene::{owner_name, SceneContact};
use crate::grasp::closure::{is_force_closure, ContactPoint, MAX_CLOSURE_CONTACTS};
use crate::scenario::{object_props, ObjectProps};
use crate::scenario::{ActiveArms, FieldError, Scenario, TimeoutMode};
use crate::sim::components::{Contact, Outcome};
use crate::sim::shard::{Layout, SameEnvOnly, ShardPhysics};
use crate::sim::systems::{classify, fill_contacts, right_touches_left, robot_part, state_vector};

/// How far beyond its limits a reported joint angle may be, rad: a robot's encoders and
/// rapier's soft limits both overshoot a little.
pub const JOINT_LIMIT_SLACK: f32 = 0.01;

/// How deep the object may sink into the robot before a state is refused as an
/// overlap, m: an observed pose carries the observer's error, and a grasp pressed by
/// the motors penetrates by a few millimetres in the simulator too.
pub const OVERLAP_DEPTH: f32 = 0.01;

/// How far from the torso origin an object pose may be, in arm reaches: farther is a
/// measurement error, not a state (within it, beyond one reach, is the state "too far").
pub const MAX_OBJECT_REACHES: f32 = 10.0;

/// Checks joint angles for `sc`: one per link (right arm from the shoulder, then the
/// left), finite, within each joint's limits (hugging positive) up to
/// [`JOINT_LIMIT_SLACK`].
pub fn check_joints(sc: &Scenario, joints: &[f32]) -> Result<(), FieldError> {
    let n = sc.robot.links.len();
    if joints.len() != 2 * n {
        return Err(FieldError::new(
            "joints",
            format!(
                "expected {} angles (rad: the right arm's {n} from the shoulder, then the \
                 left's), got {}",
                2 * n,
                joints.len()
            ),
        ));
    }
    for (k, &a) in joints.iter().enumerate() {
        let field = format!("joints[{k}]");
        if !a.is_finite() {
            return Err(FieldError::new(field, format!("{a} is not a finite angle")));
        }
        let [lo, hi] = sc.robot.links[k % n].limits;
        if a < lo - JOINT_LIMIT_SLACK || a > hi + JOINT_LIMIT_SLACK {
            return Err(FieldError::new(
                field,
                format!("{a} rad is outside the joint's limits [{lo}, {hi}]"),
            ));
        }
    }
    Ok(())
}

/// Checks an object pose (x, y in m, θ in rad, torso frame): three finite numbers within
/// [`MAX_OBJECT_REACHES`] reaches of the torso origin.
pub fn check_object(sc: &Scenario, object: &[f32]) -> Result<[f32; 3], FieldError> {
    let pose: [f32; 3] = object.try_into().map_err(|_| {
        FieldError::new(
            "object",
            format!(
                "expected [x, y, theta] (m, m, rad), got {} numbers",
                object.len()
            ),
        )
    })?;
    if let Some(k) = pose.iter().position(|v| !v.is_finite()) {
        return Err(FieldError::new(
            format!("object[{k}]"),
            format!("{} is not a finite number", pose[k]),
        ));
    }
    let far = MAX_OBJECT_REACHES * sc.reach();
    let d = Vec2::new(pose[0], pose[1]).length();
    if d > far {
        return Err(FieldError::new(
            "object",
            format!(
                "({}, {}) is {d} m from the torso, beyond {far} m",
                pose[0], pose[1]
            ),
        ));
    }
    Ok(pose)
}

/// What the simulator makes of one state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Robot–object contacts within the contact tolerance, with their owners.
    pub contacts: Vec<SceneContact>,
    /// Whether the contacts hold the object in force closure.
    pub closure: bool,
    /// The Ferrari–Canny ε of the contacts when they are in closure (L1 grasp,
    /// μ = `physics.mu_robot`, torques over the radius of gyration).
    pub epsilon: Option<f32>,
    /// Whether a right-arm link touches a left-arm link.
    pub arms_touch: bool,
    /// Whether the object's centre of mass is beyond the arm's reach.
    pub too_far: bool,
    /// The reward of the state (the scenario's reward table).
    pub reward: f32,
    /// The episode's end this state is, if it is one (goal, too far, arms touch, time
    /// out).
    pub outcome: Option<Outcome>,
    /// Whether the state is terminal (every outcome but a time-out under
    /// `control.timeout: Truncate`).
    pub terminal: bool,
    /// The object's centre of mass, torso frame, m.
    pub com: [f32; 2],
    /// The learner's state vector of the state.
    pub obs: Vec<f32>,
}

/// A one-env world for judging given states. Allocates only in [`Probe::new`] and in
/// the [`Verdict`] it returns.
pub struct Probe {
    sc: Scenario,
    world: ShardPhysics,
    collision: CollisionPipeline,
    object: ObjectProps,
    pool: Vec<Contact>,
}

impl Probe {
    /// A probe of `sc` (a validated scenario).
    pub fn new(sc: &Scenario) -> anyhow::Result<Probe> {
        sc.validate()
            .map_err(|FieldError { field, reason }| anyhow::anyhow!("{field}: {reason}"))?;
        let start = sc.test_region.points()[0];
        let start = [start[0], start[1], sc.test_region.rotation];
        Ok(Probe {
            sc: sc.clone(),
            world: ShardPhysics::build(sc, 1, &[start], Layout::Stacked),
            collision: CollisionPipeline::new(),
            object: object_props(sc),
            pool: vec![Contact::default(); MAX_CLOSURE_CONTACTS],
        })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.sc
    }

    /// The object's radius of gyration, m (the torque scale of closure and ε).
    pub fn gyration_radius(&self) -> f32 {
        self.object.gyration_radius
    }

    /// The verdict of the robot at `joints` (rad, hugging positive, right arm from the
    /// shoulder then the left) with the object at `object` (x, y, θ, torso frame), after
    /// `actions_taken` actions of an episode (a time-out at the scenario's action cap;
    /// 0 for a state outside an episode). Refuses joints that [`check_joints`] refuses
    /// and an object sunk more than [`OVERLAP_DEPTH`] into the robot.
    pub fn judge(
        &mut self,
        joints: &[f32],
        object: [f32; 3],
        actions_taken: u32,
    ) -> Result<Verdict, FieldError> {
        check_joints(&self.sc, joints)?;
        check_object(&self.sc, &object)?;
        let w = &mut self.world;
        w.place_env(&self.sc, 0, Vec2::ZERO, joints, object);
        let prediction = w.params.prediction_distance();
        self.collision.step(
            prediction,
            &mut w.islands,
            &mut w.broad,
            &mut w.narrow,
            &mut w.bodies,
            &mut w.colliders,
            &SameEnvOnly,
            &(),
        );
        if let Some((owner, depth)) = self.deepest_overlap() {
            return Err(FieldError::new(
                "object",
                format!(
                    "overlaps the robot ({owner}) by {:.1} mm (at most {} mm)",
                    depth * 1e3,
                    OVERLAP_DEPTH * 1e3
                ),
            ));
        }
        let sc = &self.sc;
        let w = &self.world;
        let tol = sc.physics.contact_tolerance;
        let n = fill_contacts(w, 0, Vec2::ZERO, &mut self.pool, tol);
        let com = w.bodies[w.envs[0].object].center_of_mass();
        let mut pts = [ContactPoint::default(); MAX_CLOSURE_CONTACTS];
        for (p, c) in pts.iter_mut().zip(&self.pool[..n]) {
            *p = c.point;
        }
        let (mu, scale) = (sc.physics.mu_robot, self.object.gyration_radius);
        let closure = is_force_closure(&pts[..n], com, mu, scale);
        let epsilon = closure
            .then(|| crate::grasp::quality::ferrari_canny(&pts[..n], com, mu, scale).ok())
            .flatten();
        let links = sc.robot.links.len();
        let right = w.envs[0].links[..links].iter().map(|l| l.1);
        let arms_touch = right_touches_left(w, 0, right, tol);
        let too_far = com.length() > sc.reach();
        let truncate = sc.control.timeout == TimeoutMode::Truncate;
        let (reward, outcome) = classify(
            &sc.rewards,
            false,
            arms_touch,
            closure,
            too_far,
            actions_taken >= sc.control.action_cap,
            truncate,
            n as u16,
        );
        let both = sc.robot.active_arms == ActiveArms::Both;
        let active = joints
            .iter()
            .enumerate()
            .filter(|&(k, _)| k < links || both)
            .map(|(_, &a)| a);
        let obs = state_vector(sc, active, object, actions_taken);
        Ok(Verdict {
            contacts: self.pool[..n]
                .iter()
                .map(|c| SceneContact {
                    point: c.point.point.into(),
                    normal: c.point.normal.into(),
                    owner: owner_name(c.toucher),
                })
                .collect(),
            closure,
            epsilon,
            arms_touch,
            too_far,
            reward,
            outcome,
            terminal: outcome.is_some_and(|o| o.is_terminal(sc.control.timeout)),
            com: com.into(),
            obs: obs[..sc.state_dim()].to_vec(),
        })
    }

    /// The robot part sunk deepest into the object, and how deep, if deeper than
    /// [`OVERLAP_DEPTH`].
    fn deepest_overlap(&self) -> Option<(String, f32)> {
        let w = &self.world;
        let mut worst: Option<(String, f32)> = None;
        for &obj in &w.envs[0].object_colliders {
            for pair in w.narrow.contact_pairs_with(obj) {
                let other = if pair.collider1 == obj {
                    pair.collider2
                } else {
                    pair.collider1
                };
                let Some(owner) = robot_part(w, other) else {
                    continue;
                };
                for m in pair.manifolds() {
                    for p in &m.points {
                        let depth = -p.dist;
                        if depth > OVERLAP_DEPTH && worst.as_ref().is_none_or(|w| depth > w.1) {
                            worst = Some((owner_name(owner), depth));
                        }
                    }
                }
            }
        }
        worst
    }
}
