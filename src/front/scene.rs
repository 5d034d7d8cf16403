//! Scenes as plain data: what an environment looks like at one physics step, for
//! anything that draws or inspects it (replays, videos, a viewer).
//!
//! A scene is two parts: the [`SceneGeometry`] of a scenario (torso, shoulders, the
//! object's outline in its own frame, the table, the test region — fixed for a run) and
//! one [`SceneFrame`] per moment (joint angles, link poses, the object's pose, the
//! contacts of the last physics step with their normals and owners, the closure
//! verdict of those contacts, the action under way, reward and return so far). Both
//! are in the torso frame (+x to the robot's right, +y ahead, metres, radians) and
//! serialise with serde, so a drawing crate needs nothing of the engine.
//!
//! [`capture`] reads a frame out of a shard world without changing it; the replay
//! recorder ([`crate::front::replay`]) calls it after every physics step and
//! [`crate::front::batch::BatchEnv::scene`] on demand. Capturing allocates (it builds the
//! frame): it is an observer of the tick, never part of it.

use bevy_ecs::prelude::*;
use serde::Serialize;

use crate::grasp::closure::{is_force_closure, ContactPoint, MAX_CLOSURE_CONTACTS};
use crate::scenario::{object_parts, ActiveArms, FieldError, Scenario};
use crate::sim::components::{
    touchers_name, Arm, Contact, EnvState, Link, Object, Outcome, Phase, Side, Toucher,
};
use crate::sim::engine::SimConfig;
use crate::sim::shard::ShardPhysics;
use crate::sim::step::StepParams;
use crate::sim::systems::fill_contacts;

/// One convex piece of an outline.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Outline {
    /// A convex polygon, vertices counter-clockwise (boxes are polygons of four).
    Polygon {
        /// The vertices, m.
        vertices: Vec<[f32; 2]>,
    },
    /// A disc.
    Circle {
        /// Its centre, m.
        center: [f32; 2],
        /// Its radius, m.
        radius: f32,
    },
}

/// The fixed parts of a scenario's scene, in the torso frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneGeometry {
    /// The scenario's name.
    pub scenario: String,
    /// Torso box centre, m.
    pub torso_center: [f32; 2],
    /// Torso box half-extents, m.
    pub torso_half_extents: [f32; 2],
    /// Shoulder joints: right, left, m.
    pub shoulders: [[f32; 2]; 2],
    /// Links per arm.
    pub links_per_arm: usize,
    /// Whether each link is driven by the policy (right arm's links first).
    pub active: Vec<bool>,
    /// Name of each link: `r0`…, then `l0`… (from the shoulder).
    pub link_names: Vec<String>,
    /// The object's convex parts in its own frame (origin = the pose the state reports),
    /// as the physics builds them.
    pub object: Vec<Outline>,
    /// The table: the object positions the state covers, `[[x_lo, x_hi], [y_lo, y_hi]]`
    /// (`features.x`, `features.y`), m.
    pub table: [[f32; 2]; 2],
    /// Centre of the square test region, m.
    pub region_center: [f32; 2],
    /// Side of the test region, m.
    pub region_size: f32,
    /// The test points, in test-point order, m.
    pub test_points: Vec<[f32; 2]>,
    /// Arm reach (an object whose centre gets farther from the origin is lost), m.
    pub reach: f32,
    /// Robot–object friction: each contact's friction cone has half-angle atan μ.
    pub mu: f32,
    /// Actions per episode before a time-out.
    pub action_cap: u32,
    /// Physics time step, s.
    pub dt: f32,
}

impl SceneGeometry {
    /// The geometry of `sc`. A scenario that passed validation always has one.
    pub fn new(sc: &Scenario) -> anyhow::Result<SceneGeometry> {
        let parts = object_parts(&sc.object.shape)
            .map_err(|FieldError { field, reason }| anyhow::anyhow!("{field}: {reason}"))?;
        let mut object = Vec::with_capacity(parts.len());
        for part in &parts {
            let place = |p: glam::Vec2| {
                let q = part.pose * p;
                [q.x, q.y]
            };
            let outline = if let Some(b) = part.shape.as_ball() {
                Outline::Circle {
                    center: place(glam::Vec2::ZERO),
                    radius: b.radius,
                }
            } else if let Some(c) = part.shape.as_cuboid() {
                let h = c.half_extents;
                Outline::Polygon {
                    vertices: [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
                        .map(|[sx, sy]| place(glam::Vec2::new(sx * h.x, sy * h.y)))
                        .to_vec(),
                }
            } else if let Some(p) = part.shape.as_convex_polygon() {
                Outline::Polygon {
                    vertices: p.points().iter().map(|&v| place(v)).collect(),
                }
            } else {
                anyhow::bail!(
                    "object part {}: a shape the scene cannot outline",
                    part.name
                );
            };
            object.push(outline);
        }
        let r = &sc.robot;
        let n = r.links.len();
        let both = r.active_arms == ActiveArms::Both;
        Ok(SceneGeometry {
            scenario: sc.name.clone(),
            torso_center: r.torso_center,
            torso_half_extents: r.torso_half_extents,
            shoulders: [r.shoulder, [-r.shoulder[0], r.shoulder[1]]],
            links_per_arm: n,
            active: (0..2 * n).map(|k| k < n || both).collect(),
            link_names: (0..2 * n)
                .map(|k| format!("{}{}", if k < n { 'r' } else { 'l' }, k % n))
                .collect(),
            object,
            table: [sc.features.x, sc.features.y],
            region_center: sc.test_region.center,
            region_size: sc.test_region.size,
            test_points: sc.test_region.points(),
            reach: sc.reach(),
            mu: sc.physics.mu_robot,
            action_cap: sc.control.action_cap,
            dt: sc.physics.dt,
        })
    }
}

/// A link's capsule at one moment: the segment between its joint and its far end,
/// and its radius.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinkPose {
    /// The proximal end (its joint), m.
    pub a: [f32; 2],
    /// The distal end, m.
    pub b: [f32; 2],
    /// Capsule radius, m.
    pub radius: f32,
}

/// A robot–object contact point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneContact {
    /// The point on the object's surface, m.
    pub point: [f32; 2],
    /// The unit normal pointing into the object.
    pub normal: [f32; 2],
    /// What touches the object: `torso`, `r0`… or `l0`….
    pub owner: String,
}

/// An environment at one moment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneFrame {
    /// Physics steps since the episode began.
    pub step: u32,
    /// Number (1-based) of the action under way, or of the action that just ended at
    /// a decision point; 0 before the first.
    pub action_number: u32,
    /// Index of that action (`0..3^driven joints`); `None` before the first.
    pub action: Option<u16>,
    /// Per link (right arm's first): the action's joint increment as +1, 0 or −1
    /// (0 for a link the policy does not drive); empty before the first action.
    pub deltas: Vec<i8>,
    /// Whether this moment is a decision point: the action just ended (its reward,
    /// contact count and closure verdict are the engine's).
    pub decision: bool,
    /// Measured joint angle of every link, rad ("hugging positive"), right arm first.
    pub joints: Vec<f32>,
    /// Joint targets, rad, in the same order.
    pub targets: Vec<f32>,
    /// Every link's capsule, right arm first.
    pub links: Vec<LinkPose>,
    /// Object pose: x, y (its origin), θ.
    pub object: [f32; 3],
    /// Object centre of mass, m.
    pub com: [f32; 2],
    /// Robot–object contacts of the last physics step (distance at most the contact
    /// tolerance), as the pipeline reads them.
    pub contacts: Vec<SceneContact>,
    /// Whether those contacts hold the object in force closure (the pipeline's test).
    pub closure: bool,
    /// Reward of the last completed action.
    pub reward: f32,
    /// Discounted return so far.
    pub ret: f32,
    /// How the episode ended, on the frame where it did.
    pub outcome: Option<Outcome>,
    /// While a goal's grasp is judged ([`crate::sim::hold`]): the squeeze or the hold-test
    /// run under way and its load; `None` otherwise.
    pub judging: Option<JudgeFrame>,
}

/// What a frame of a goal's judgement shows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JudgeFrame {
    /// 0: the squeeze; k ≥ 1: hold-test run k (the directions from +x
    /// counter-clockwise, then the torque +, −).
    pub part: u8,
    /// The force on the object's centre of mass, N (zero during the squeeze).
    pub force: [f32; 2],
    /// The torque on the object, N·m.
    pub torque: f32,
    /// The verdict, on the frame where it came (the episode's last).
    pub held: Option<bool>,
}

/// The owner name of a contact: `torso`, `r0`… or `l0`….
pub fn owner_name(t: Toucher) -> String {
    touchers_name(t.bit())
}

/// Captures env `slot` of a shard `world` as it stands, `step` physics steps into its
/// episode (the caller counts them). The world is not changed.
///
/// The contacts are those of the last physics step, read from the shard's manifolds
/// with the pipeline's own function, and `closure` is the pipeline's force-closure test
/// of them: at a decision point they are exactly what the episode's decision saw.
///
/// # Panics
/// If the world is not an engine's shard world or `slot` is not one of its envs.
pub fn capture(world: &mut World, slot: usize, step: u32) -> SceneFrame {
    let env = world
        .query::<&EnvState>()
        .iter(world)
        .nth(slot)
        .expect("env slot in this shard")
        .clone();
    let object = world
        .query::<&Object>()
        .iter(world)
        .nth(slot)
        .expect("object of the env")
        .clone();
    let verdict_result = world
        .query::<&crate::sim::hold::GraspCheck>()
        .iter(world)
        .nth(slot)
        .and_then(|c| c.result);
    let cfg = world.resource::<SimConfig>();
    let per_env = cfg.links_per_env;
    let mut q = world.query::<&Link>();
    let links: Vec<Link> = q
        .iter(world)
        .skip(slot * per_env)
        .take(per_env)
        .cloned()
        .collect();
    let arms = Arm::of_env(world, slot);
    let cfg = world.resource::<SimConfig>();
    let step_params = world.resource::<StepParams>();
    let shard = world.resource::<ShardPhysics>();
    let mut pool = vec![Contact::default(); cfg.contact_slots];
    let n = fill_contacts(
        shard,
        slot,
        env.offset,
        &mut pool,
        step_params.contact_tolerance,
    );
    let mut pts = [ContactPoint::default(); MAX_CLOSURE_CONTACTS];
    for (p, c) in pts.iter_mut().zip(&pool[..n]) {
        *p = c.point;
    }
    let closure = is_force_closure(
        &pts[..n.min(MAX_CLOSURE_CONTACTS)],
        object.com,
        cfg.scenario.physics.mu_robot,
        cfg.object.gyration_radius,
    );
    let contacts = pool[..n]
        .iter()
        .map(|c| SceneContact {
            point: c.point.point.into(),
            normal: c.point.normal.into(),
            owner: owner_name(c.toucher),
        })
        .collect();
    let link_poses = links
        .iter()
        .map(|l| {
            let rb = &shard.bodies[l.body];
            let c = rb.translation() - env.offset;
            let axis = *rb.rotation() * glam::Vec2::X * l.half_length;
            // The joint is at the end nearer the torso's midline: −axis on the right
            // arm, +axis on the left (the left arm is the mirror image).
            let (a, b) = match l.side {
                Side::Right => (c - axis, c + axis),
                Side::Left => (c + axis, c - axis),
            };
            LinkPose {
                a: a.into(),
                b: b.into(),
                radius: l.radius,
            }
        })
        .collect();
    let started = env.actions_taken > 0 || env.phase == Phase::Acting;
    // The goal decision itself leaves the env at the start of its squeeze.
    let judging = match env.phase {
        Phase::Judging { part, step } if (part, step) != (0, 0) => Some(part),
        _ => None,
    };
    // Right after a verdict that let the episode go on (`hold.goal: Held`) the env is at
    // no decision: its last action's steps were cleared by the judgement.
    let verdict = env.actions_taken > 0
        && env.steps_in_action == 0
        && !matches!(
            env.phase,
            Phase::Acting | Phase::Judging { .. } | Phase::Squeeze
        );
    let decision =
        env.actions_taken > 0 && env.phase != Phase::Acting && judging.is_none() && !verdict;
    let judging = judging.map(|part| {
        let d = if part == 0 {
            crate::sim::hold::Disturbance::NONE
        } else {
            crate::sim::hold::disturbance(
                &cfg.scenario.hold,
                u32::from(part - 1),
                object.physics.mass,
                cfg.object.gyration_radius,
                cfg.scenario.physics.gravity,
            )
        };
        JudgeFrame {
            part,
            force: d.force.into(),
            torque: d.torque,
            held: None,
        }
    });
    let judging = if verdict {
        verdict_result.map(|r| JudgeFrame {
            part: r.failed_run,
            force: [0.0, 0.0],
            torque: 0.0,
            held: Some(r.holds),
        })
    } else {
        judging
    };
    let action_number = if env.phase == Phase::Acting {
        env.actions_taken + 1
    } else {
        env.actions_taken
    };
    let deltas = if started {
        (0..links.len())
            .map(|k| {
                if !Arm::drives(&arms, k) {
                    return 0;
                }
                let d = step_params.joint_delta(env.action as usize, k);
                (d > 0.0) as i8 - (d < 0.0) as i8
            })
            .collect()
    } else {
        Vec::new()
    };
    SceneFrame {
        step,
        action_number,
        action: started.then_some(env.action),
        deltas,
        decision,
        joints: links.iter().map(|l| l.angle).collect(),
        targets: links.iter().map(|l| l.target).collect(),
        links: link_poses,
        object: object.pose,
        com: object.com.into(),
        contacts,
        closure,
        reward: env.reward,
        ret: env.ret,
        outcome: env.outcome(),
        judging,
    }
}
