//! Physics worlds: one rapier2d world ("shard") holds K environments, each in its own
//! cell `env_spacing` metres from the next, never interacting.
//!
//! Building a shard places every env's torso, links (with their motorised joints) and
//! object; [`ShardPhysics::reset_env`] puts one env back at a start pose in place.

use bevy_ecs::prelude::Resource;
use glam::Vec2;
use rapier2d::prelude::*;

use crate::components::Side;
use crate::scenario::{ConvexPart, Scenario, Shape};

/// Collision group of the torso.
const G_TORSO: Group = Group::GROUP_1;
/// Collision group of the right arm's links.
const G_RIGHT: Group = Group::GROUP_2;
/// Collision group of the left arm's links.
const G_LEFT: Group = Group::GROUP_3;
/// Collision group of the object.
const G_OBJECT: Group = Group::GROUP_4;

/// What a collider is, stored in its `user_data`: kind in the low byte, then the env's
/// slot in its shard, the side and the link index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColliderTag {
    /// The torso of env `slot`.
    Torso {
        /// Env slot within the shard.
        slot: u32,
    },
    /// A link of env `slot`.
    Link {
        /// Env slot within the shard.
        slot: u32,
        /// Arm side.
        side: Side,
        /// Link index.
        index: u8,
    },
    /// A part of the object of env `slot`.
    Object {
        /// Env slot within the shard.
        slot: u32,
    },
}

impl ColliderTag {
    /// Encodes the tag into a collider's `user_data`.
    pub fn encode(self) -> u128 {
        match self {
            ColliderTag::Torso { slot } => 1 | ((slot as u128) << 8),
            ColliderTag::Link { slot, side, index } => {
                2 | ((slot as u128) << 8)
                    | (((side == Side::Left) as u128) << 40)
                    | ((index as u128) << 48)
            }
            ColliderTag::Object { slot } => 3 | ((slot as u128) << 8),
        }
    }

    /// Decodes a collider's `user_data`.
    pub fn decode(data: u128) -> Option<ColliderTag> {
        let slot = ((data >> 8) & 0xffff_ffff) as u32;
        match data & 0xff {
            1 => Some(ColliderTag::Torso { slot }),
            2 => Some(ColliderTag::Link {
                slot,
                side: if (data >> 40) & 1 == 1 {
                    Side::Left
                } else {
                    Side::Right
                },
                index: ((data >> 48) & 0xff) as u8,
            }),
            3 => Some(ColliderTag::Object { slot }),
            _ => None,
        }
    }
}

/// Handles of one env's bodies inside its shard.
#[derive(Debug, Clone)]
pub struct EnvHandles {
    /// Torso body and collider.
    pub torso: (RigidBodyHandle, ColliderHandle),
    /// Links, right arm first, each (body, collider, joint).
    pub links: Vec<(RigidBodyHandle, ColliderHandle, ImpulseJointHandle)>,
    /// Object body.
    pub object: RigidBodyHandle,
    /// Object colliders, one per part (consecutive handles are not guaranteed: kept all).
    pub object_colliders: Vec<ColliderHandle>,
}

/// Mass properties of the object that the pipeline needs besides rapier's.
#[derive(Debug, Clone, Copy)]
pub struct ObjectProps {
    /// Mass, kg.
    pub mass: f32,
    /// Moment of inertia about the centre of mass, kg·m².
    pub inertia: f32,
    /// Radius of gyration sqrt(I/m), m: the torque scale of the closure test.
    pub gyration_radius: f32,
    /// Mean distance of the footprint from the centre of mass, m: the lever arm of the
    /// table's frictional torque under uniform pressure.
    pub friction_radius: f32,
}

/// A rapier world holding K environments, with its own pipeline.
#[derive(Resource)]
pub struct ShardPhysics {
    /// Bodies.
    pub bodies: RigidBodySet,
    /// Colliders.
    pub colliders: ColliderSet,
    /// Impulse joints.
    pub joints: ImpulseJointSet,
    /// Multibody joints (unused, required by the step).
    pub multibody: MultibodyJointSet,
    /// Island manager.
    pub islands: IslandManager,
    /// Broad phase.
    pub broad: BroadPhaseBvh,
    /// Narrow phase.
    pub narrow: NarrowPhase,
    /// CCD solver.
    pub ccd: CCDSolver,
    /// Soft bodies (unused, required by the step).
    pub soft: SoftBodySet,
    /// This world's own pipeline (never shared: it caches joint constraints).
    pub pipeline: PhysicsPipeline,
    /// Integration parameters.
    pub params: IntegrationParameters,
    /// Per env slot: its handles.
    pub envs: Vec<EnvHandles>,
    /// Whether any env of the shard still needs stepping this tick.
    pub awake: bool,
}

/// The object's convex parts as rapier shapes in the object frame.
pub fn object_parts(shape: &Shape) -> Vec<(Pose, SharedShape)> {
    fn poly(vertices: &[[f32; 2]]) -> SharedShape {
        let pts: Vec<Vector> = vertices.iter().map(|v| Vector::new(v[0], v[1])).collect();
        SharedShape::convex_polyline(pts.clone())
            .or_else(|| SharedShape::convex_hull(&pts))
            .unwrap_or_else(|| SharedShape::ball(1e-3))
    }
    match shape {
        Shape::Box { half_extents } => vec![(
            Pose::IDENTITY,
            SharedShape::cuboid(half_extents[0], half_extents[1]),
        )],
        Shape::Circle { radius } => vec![(Pose::IDENTITY, SharedShape::ball(*radius))],
        Shape::Polygon { vertices } => vec![(Pose::IDENTITY, poly(vertices))],
        Shape::Compound { parts } => parts
            .iter()
            .map(|p| match p {
                ConvexPart::Box {
                    center,
                    half_extents,
                } => (
                    Pose::new(Vector::new(center[0], center[1]), 0.0),
                    SharedShape::cuboid(half_extents[0], half_extents[1]),
                ),
                ConvexPart::Polygon { vertices } => (Pose::IDENTITY, poly(vertices)),
            })
            .collect(),
    }
}

/// Computes the object's area-weighted properties by sampling its footprint.
pub fn object_props(scenario: &Scenario) -> ObjectProps {
    let parts = object_parts(&scenario.object.shape);
    let mass = scenario.object.mass;
    // Bounding box of all parts.
    let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
    for (pose, shape) in &parts {
        let aabb = shape.compute_aabb(pose);
        lo = lo.min(aabb.mins);
        hi = hi.max(aabb.maxs);
    }
    const N: usize = 160;
    let cell = (hi - lo) / N as f32;
    let (mut count, mut sum, mut sum2) = (0usize, Vec2::ZERO, 0.0f64);
    let mut inside = Vec::with_capacity(N * N);
    for j in 0..N {
        for i in 0..N {
            let p = lo + cell * Vec2::new(i as f32 + 0.5, j as f32 + 0.5);
            if parts
                .iter()
                .any(|(pose, s)| s.contains_local_point(pose.inverse() * p))
            {
                count += 1;
                sum += p;
                inside.push(p);
            }
        }
    }
    let com = sum / count.max(1) as f32;
    let mut mean_r = 0.0f64;
    for p in &inside {
        let d = (*p - com).length() as f64;
        mean_r += d;
        sum2 += d * d;
    }
    let n = inside.len().max(1) as f64;
    let inertia = (mass as f64 * sum2 / n) as f32;
    ObjectProps {
        mass,
        inertia,
        gyration_radius: (sum2 / n).sqrt() as f32,
        friction_radius: (mean_r / n) as f32,
    }
}

impl ShardPhysics {
    /// Builds a world with `count` envs at their zero pose and the object at `start`.
    pub fn build(scenario: &Scenario, count: usize, starts: &[[f32; 3]]) -> ShardPhysics {
        let params = crate::step::integration_parameters(&scenario.physics);
        let mut shard = ShardPhysics {
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            joints: ImpulseJointSet::new(),
            multibody: MultibodyJointSet::new(),
            islands: IslandManager::new(),
            broad: BroadPhaseBvh::new(),
            narrow: NarrowPhase::new(),
            ccd: CCDSolver::new(),
            soft: SoftBodySet::new(),
            pipeline: PhysicsPipeline::new(),
            params,
            envs: Vec::with_capacity(count),
            awake: true,
        };
        for (slot, &start) in starts.iter().enumerate().take(count) {
            let offset = env_offset(scenario, slot);
            let h = shard.add_env(scenario, slot as u32, offset, start);
            shard.envs.push(h);
        }
        shard
    }

    fn add_env(&mut self, sc: &Scenario, slot: u32, offset: Vec2, start: [f32; 3]) -> EnvHandles {
        let robot = &sc.robot;
        let mu = sc.physics.mu_robot;
        let tc = Vec2::from(robot.torso_center);
        let torso = self
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(offset + tc));
        let torso_col = self.colliders.insert_with_parent(
            ColliderBuilder::cuboid(robot.torso_half_extents[0], robot.torso_half_extents[1])
                .friction(mu)
                .collision_groups(InteractionGroups::new(
                    G_TORSO,
                    G_OBJECT,
                    InteractionTestMode::And,
                ))
                .user_data(ColliderTag::Torso { slot }.encode()),
            torso,
            &mut self.bodies,
        );
        let mut links = Vec::with_capacity(2 * robot.links.len());
        for side in [Side::Right, Side::Left] {
            let s = side.sign();
            let (member, other) = match side {
                Side::Right => (G_RIGHT, G_LEFT),
                Side::Left => (G_LEFT, G_RIGHT),
            };
            let mut parent = torso;
            // Joint position in the parent's frame.
            let shoulder = Vec2::new(s * robot.shoulder[0], robot.shoulder[1]);
            let mut anchor1 = shoulder - tc;
            let mut x = robot.shoulder[0];
            for (i, l) in robot.links.iter().enumerate() {
                let half = 0.5 * l.length;
                let centre = offset + Vec2::new(s * (x + half), robot.shoulder[1]);
                let body = self.bodies.insert(
                    RigidBodyBuilder::dynamic()
                        .translation(centre)
                        .can_sleep(false),
                );
                let col = self.colliders.insert_with_parent(
                    ColliderBuilder::capsule_x(half, l.radius)
                        .mass(l.mass)
                        .friction(mu)
                        .collision_groups(InteractionGroups::new(
                            member,
                            other | G_OBJECT,
                            InteractionTestMode::And,
                        ))
                        .user_data(
                            ColliderTag::Link {
                                slot,
                                side,
                                index: i as u8,
                            }
                            .encode(),
                        ),
                    body,
                    &mut self.bodies,
                );
                let limits = match side {
                    Side::Right => l.limits,
                    Side::Left => [-l.limits[1], -l.limits[0]],
                };
                let joint = RevoluteJointBuilder::new()
                    .local_anchor1(anchor1)
                    .local_anchor2(Vector::new(-s * half, 0.0))
                    .limits(limits)
                    .contacts_enabled(false)
                    .motor_model(MotorModel::ForceBased)
                    .motor_position(0.0, l.kp, l.kd)
                    .motor_max_force(l.torque_max)
                    .build();
                let jh = self.joints.insert(parent, body, joint, true);
                links.push((body, col, jh));
                parent = body;
                anchor1 = Vector::new(s * half, 0.0);
                x += l.length;
            }
        }
        let (object, object_colliders) = self.add_object(sc, slot, offset, start);
        EnvHandles {
            torso: (torso, torso_col),
            links,
            object,
            object_colliders,
        }
    }

    fn add_object(
        &mut self,
        sc: &Scenario,
        slot: u32,
        offset: Vec2,
        start: [f32; 3],
    ) -> (RigidBodyHandle, Vec<ColliderHandle>) {
        let parts = object_parts(&sc.object.shape);
        let area: f32 = parts
            .iter()
            .map(|(_, s)| s.mass_properties(1.0).mass())
            .sum();
        let density = sc.object.mass / area;
        let body = self.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(Pose::new(offset + Vec2::new(start[0], start[1]), start[2]))
                .can_sleep(false),
        );
        let mut cols = Vec::with_capacity(parts.len());
        for (pose, shape) in parts {
            let c = self.colliders.insert_with_parent(
                ColliderBuilder::new(shape)
                    .position(pose)
                    .density(density)
                    .friction(sc.physics.mu_robot)
                    .collision_groups(InteractionGroups::new(
                        G_OBJECT,
                        G_TORSO | G_RIGHT | G_LEFT,
                        InteractionTestMode::And,
                    ))
                    .user_data(ColliderTag::Object { slot }.encode()),
                body,
                &mut self.bodies,
            );
            cols.push(c);
        }
        (body, cols)
    }

    /// Puts env `slot` back at its zero pose with the object at `start` (torso frame),
    /// all velocities zero, motor targets zero and joint impulses cleared, in place.
    pub fn reset_env(&mut self, sc: &Scenario, slot: usize, offset: Vec2, start: [f32; 3]) {
        let robot = &sc.robot;
        let n = robot.links.len();
        let h = &self.envs[slot];
        for (k, (body, _, jh)) in h.links.iter().enumerate() {
            let side = if k < n { Side::Right } else { Side::Left };
            let i = k % n;
            let x: f32 = robot.shoulder[0]
                + robot.links[..i].iter().map(|l| l.length).sum::<f32>()
                + 0.5 * robot.links[i].length;
            let rb = &mut self.bodies[*body];
            rb.set_position(
                Pose::new(offset + Vec2::new(side.sign() * x, robot.shoulder[1]), 0.0),
                true,
            );
            rb.set_linvel(Vector::ZERO, true);
            rb.set_angvel(0.0, true);
            if let Some(j) = self.joints.get_mut(*jh, true) {
                j.impulses = Default::default();
                if let Some(rev) = j.data.as_revolute_mut() {
                    let l = &robot.links[i];
                    rev.set_motor_position(0.0, l.kp, l.kd);
                }
            }
        }
        let rb = &mut self.bodies[h.object];
        rb.set_position(
            Pose::new(offset + Vec2::new(start[0], start[1]), start[2]),
            true,
        );
        rb.set_linvel(Vector::ZERO, true);
        rb.set_angvel(0.0, true);
    }

    /// Angle (rapier's convention: child relative to parent, counter-clockwise) and
    /// relative angular velocity of a revolute joint.
    pub fn joint_angle(&self, joint: ImpulseJointHandle) -> Option<(f32, f32)> {
        let j = self.joints.get(joint)?;
        let b1 = self.bodies.get(j.body1())?;
        let b2 = self.bodies.get(j.body2())?;
        let angle = j.data.as_revolute()?.angle(b1.rotation(), b2.rotation());
        Some((angle, b2.angvel() - b1.angvel()))
    }

    /// One physics step of the whole world.
    pub fn step(&mut self) {
        self.pipeline.step(
            Vector::ZERO,
            &self.params,
            &mut self.islands,
            &mut self.broad,
            &mut self.narrow,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.joints,
            &mut self.multibody,
            &mut self.soft,
            &mut self.ccd,
            &(),
            &(),
        );
    }
}

/// Origin of env slot `slot`'s cell: a square grid of cells `env_spacing` apart.
pub fn env_offset(sc: &Scenario, slot: usize) -> Vec2 {
    const ROW: usize = 8;
    let d = sc.physics.env_spacing;
    Vec2::new((slot % ROW) as f32 * d, (slot / ROW) as f32 * d)
}
