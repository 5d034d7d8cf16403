//! Physics worlds: one rapier2d world ("shard") holds K environments that never interact:
//! stacked at the origin in worlds of up to [`EXACT_ENVS_PER_WORLD`] envs
//! (each then runs bit for bit as alone), in cells `env_spacing` metres apart beyond
//! ([`Layout`]).
//!
//! Building a shard places every env's torso, links (with their motorised joints) and
//! object; [`ShardPhysics::reset_env`] puts one env back at a start pose in place and
//! [`ShardPhysics::retire_env`] takes a finished env out of the simulation.
//!
//! **Envs never interact.** The collision groups keep envs apart whatever their distance
//! (stacked, or in cells laid out in a square around the origin, [`env_offset`]):
//! each of the first [`GROUP_COLOURS`] envs of a world has its own three group bits, so in
//! worlds of K ≤ 9 the groups alone separate them, at no cost; in
//! larger worlds the bits repeat (every 3 cells in x and in y, so same-coloured envs are
//! never neighbours) and the [`SameEnvOnly`] contact filter drops any pair of colliders of
//! two envs.
//!
//! **When contacts are read.** rapier computes the contact manifolds at the start of a
//! step, before it integrates, so the contacts and the arms-touch test read after a
//! step (`systems/collect_contacts.rs`, `systems/sync.rs`) describe the geometry one step
//! earlier than the poses they are paired with: each distance is off by at most how far
//! the two bodies moved relative to each other in that step, dt × the relative speed of
//! their surface points. Measured over base- and random-policy episodes of the reference
//! scenarios (`tests/episodes.rs`,
//! `read_contacts_are_one_step_behind_the_poses_within_the_motion_bound`): at most
//! 10.7 mm (at ~1 m/s, within its 16 mm bound), and about 1 % of the pairs read lie on the
//! other side of the contact tolerance after the step. Reading fresh contacts would
//! need a narrow-phase update per decision and would change every result.

use bevy_ecs::prelude::Resource;
use glam::Vec2;
use rapier2d::prelude::*;

use crate::scenario::{object_parts_or_dot, Scenario};
use crate::sim::components::Side;
use crate::sim::episode::EpisodePhysics;

/// Number of distinct collision-group colours: 32 group bits, three per colour.
pub const GROUP_COLOURS: usize = 9;

/// What a collider is, for its collision groups.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Torso,
    Right,
    Left,
    Object,
}

/// The collision groups of a collider of `kind` in the env of colour `colour` (bits
/// x, y, z = 3c, 3c + 1, 3c + 2): torso {x} against {z}, right links {x} against {y, z},
/// left links {y} against {x, z}, object {z} against {x, y}. Within one colour exactly
/// torso–object, link–object and right–left pairs collide; across colours nothing does.
fn groups(kind: Kind, colour: usize) -> InteractionGroups {
    let bit = |i: u32| Group::from_bits_truncate(1 << (3 * colour as u32 + i));
    let (x, y, z) = (bit(0), bit(1), bit(2));
    let (member, filter) = match kind {
        Kind::Torso => (x, z),
        Kind::Right => (x, y | z),
        Kind::Left => (y, x | z),
        Kind::Object => (z, x | y),
    };
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

/// The collision-group colour of env slot `slot`: its cell's (column mod 3, row mod 3),
/// so that the nine cells of any 3 × 3 block of the layout (the first nine slots among
/// them) differ.
pub fn group_colour(slot: usize) -> usize {
    let (c, r) = env_cell(slot);
    (c.rem_euclid(3) + 3 * r.rem_euclid(3)) as usize
}

/// rapier contact filter of worlds of more than [`GROUP_COLOURS`] envs: a pair of
/// colliders of two different envs (their [`ColliderTag`] slots differ) never collides.
/// Called only for colliders built with `ActiveHooks::FILTER_CONTACT_PAIRS`, i.e. only in
/// such worlds.
#[derive(Debug, Clone, Copy, Default)]
pub struct SameEnvOnly;

impl PhysicsHooks for SameEnvOnly {
    fn filter_contact_pair(&self, context: &PairFilterContext) -> Option<SolverFlags> {
        let slot = |h: ColliderHandle| {
            context
                .colliders
                .get(h)
                .and_then(|c| ColliderTag::decode(c.user_data))
                .map(ColliderTag::slot)
        };
        (slot(context.collider1) == slot(context.collider2)).then(SolverFlags::default)
    }
}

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

    /// The env slot of the collider.
    pub fn slot(self) -> u32 {
        match self {
            ColliderTag::Torso { slot }
            | ColliderTag::Link { slot, .. }
            | ColliderTag::Object { slot } => slot,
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
    /// The object's nominal density (its mass over its area), kg/m².
    pub object_density: f32,
    /// Origin of the env's cell in world coordinates ([`Layout`]).
    pub offset: Vec2,
}

/// The most envs one physics world holds while every env still runs bit for bit as in a
/// world of its own (stacked at the origin, [`Layout::Stacked`], with rapier's colour
/// thresholds at [`crate::sim::step::PARALLEL_COLOUR_THRESHOLD`]), whatever phase its
/// world-mates are at; the default of every command and of the batch API. Larger worlds
/// are faster per env-step only a little and couple envs (`tests/it/packing.rs`).
pub const EXACT_ENVS_PER_WORLD: usize = 16;

/// Where the envs of one world are placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Every env at the origin, on top of each other, kept apart by the collision groups
    /// and the contact filter alone: an env computes at exactly the coordinates it has in
    /// a world of its own, so (with rapier's colour thresholds at
    /// [`crate::sim::step::PARALLEL_COLOUR_THRESHOLD`]) its trajectory is bit for bit the one
    /// it has alone. The layout of worlds of at most
    /// [`EXACT_ENVS_PER_WORLD`] envs.
    Stacked,
    /// Cells `physics.env_spacing` apart on a square spiral around the origin
    /// ([`env_offset`]): far fewer broad-phase pairs than [`Layout::Stacked`] in large
    /// worlds, but an env's coordinates (and so its last bits) depend on its slot.
    Spread,
}

impl Layout {
    /// The layout of worlds of `k` envs: [`Layout::Stacked`] up to
    /// [`EXACT_ENVS_PER_WORLD`], [`Layout::Spread`] beyond.
    pub fn for_envs_per_world(k: usize) -> Layout {
        if k <= EXACT_ENVS_PER_WORLD {
            Layout::Stacked
        } else {
            Layout::Spread
        }
    }

    /// Origin of slot `slot`'s cell.
    pub fn offset(self, sc: &Scenario, slot: usize) -> Vec2 {
        match self {
            Layout::Stacked => Vec2::ZERO,
            Layout::Spread => env_offset(sc, slot),
        }
    }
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

impl ShardPhysics {
    /// Builds a world with `count` envs at their zero pose and the object at `start`,
    /// placed by `layout`.
    pub fn build(
        scenario: &Scenario,
        count: usize,
        starts: &[[f32; 3]],
        layout: Layout,
    ) -> ShardPhysics {
        let count = count.min(starts.len());
        let params = crate::sim::step::integration_parameters(&scenario.physics, count);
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
        // Beyond the colours, same-coloured envs share group bits: filter their pairs.
        let hooks = if count > GROUP_COLOURS {
            ActiveHooks::FILTER_CONTACT_PAIRS
        } else {
            ActiveHooks::empty()
        };
        for (slot, &start) in starts.iter().enumerate().take(count) {
            let offset = layout.offset(scenario, slot);
            let h = shard.add_env(scenario, slot as u32, offset, start, hooks);
            shard.envs.push(h);
        }
        shard
    }

    fn add_env(
        &mut self,
        sc: &Scenario,
        slot: u32,
        offset: Vec2,
        start: [f32; 3],
        hooks: ActiveHooks,
    ) -> EnvHandles {
        let robot = &sc.robot;
        let mu = sc.physics.mu_robot;
        let colour = group_colour(slot as usize);
        let tc = Vec2::from(robot.torso_center);
        let torso = self
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(offset + tc));
        let torso_col = self.colliders.insert_with_parent(
            ColliderBuilder::cuboid(robot.torso_half_extents[0], robot.torso_half_extents[1])
                .friction(mu)
                .collision_groups(groups(Kind::Torso, colour))
                .active_hooks(hooks)
                .user_data(ColliderTag::Torso { slot }.encode()),
            torso,
            &mut self.bodies,
        );
        let mut links = Vec::with_capacity(2 * robot.links.len());
        for side in [Side::Right, Side::Left] {
            let s = side.sign();
            let kind = match side {
                Side::Right => Kind::Right,
                Side::Left => Kind::Left,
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
                        .collision_groups(groups(kind, colour))
                        .active_hooks(hooks)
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
        let (object, object_colliders, object_density) =
            self.add_object(sc, slot, offset, start, hooks);
        EnvHandles {
            torso: (torso, torso_col),
            links,
            object,
            object_colliders,
            object_density,
            offset,
        }
    }

    fn add_object(
        &mut self,
        sc: &Scenario,
        slot: u32,
        offset: Vec2,
        start: [f32; 3],
        hooks: ActiveHooks,
    ) -> (RigidBodyHandle, Vec<ColliderHandle>, f32) {
        let parts = object_parts_or_dot(sc);
        let area: f32 = parts
            .iter()
            .map(|p| p.shape.mass_properties(1.0).mass())
            .sum();
        let density = sc.object.mass / area;
        let body = self.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(Pose::new(offset + Vec2::new(start[0], start[1]), start[2]))
                .can_sleep(false),
        );
        let mut cols = Vec::with_capacity(parts.len());
        let colour = group_colour(slot as usize);
        for part in parts {
            let c = self.colliders.insert_with_parent(
                ColliderBuilder::new(part.shape)
                    .position(part.pose)
                    .density(density)
                    .friction(sc.physics.mu_robot)
                    .collision_groups(groups(Kind::Object, colour))
                    .active_hooks(hooks)
                    .user_data(ColliderTag::Object { slot }.encode()),
                body,
                &mut self.bodies,
            );
            cols.push(c);
        }
        (body, cols, density)
    }

    /// Gives env `slot` the physics of an episode: the robot's and the object's colliders
    /// the friction `p.mu_robot` (equal on both sides, so that rapier's average is it), the
    /// object's colliders the density of mass `p.mass`. Called only when the scenario's
    /// noise draws these (a scenario without noise keeps the colliders as built).
    pub fn apply_episode_physics(&mut self, sc: &Scenario, slot: usize, p: &EpisodePhysics) {
        let h = &self.envs[slot];
        let density = h.object_density * p.mass / sc.object.mass;
        let robot = std::iter::once(h.torso.1).chain(h.links.iter().map(|l| l.1));
        for c in robot.chain(h.object_colliders.iter().copied()) {
            if let Some(col) = self.colliders.get_mut(c) {
                col.set_friction(p.mu_robot);
            }
        }
        for &c in &h.object_colliders {
            if let Some(col) = self.colliders.get_mut(c) {
                col.set_density(density);
            }
        }
    }

    /// Puts env `slot` back at its zero pose with the object at `start` (torso frame),
    /// all velocities zero, motor targets zero and joint impulses cleared, in place.
    pub fn reset_env(&mut self, sc: &Scenario, slot: usize, offset: Vec2, start: [f32; 3]) {
        let robot = &sc.robot;
        let n = robot.links.len();
        for k in 0..2 * n {
            let side = if k < n { Side::Right } else { Side::Left };
            let i = k % n;
            let x: f32 = robot.shoulder[0]
                + robot.links[..i].iter().map(|l| l.length).sum::<f32>()
                + 0.5 * robot.links[i].length;
            let pose = Pose::new(offset + Vec2::new(side.sign() * x, robot.shoulder[1]), 0.0);
            self.put_link(sc, slot, k, pose, 0.0);
        }
        self.put_object(slot, offset, start);
    }

    /// Puts env `slot` at the joint angles `joints` (rad, each arm's hugging direction
    /// positive, right arm first: the convention of the state and the episode records)
    /// with the object at `object` (x, y, θ, torso frame): every link where its joints
    /// place it, at rest, each motor holding its joint's angle, joint impulses cleared.
    /// The caller checks the angles ([`crate::front::probe::check_joints`]).
    ///
    /// # Panics
    /// If `joints` is not one angle per link of the env.
    pub fn place_env(
        &mut self,
        sc: &Scenario,
        slot: usize,
        offset: Vec2,
        joints: &[f32],
        object: [f32; 3],
    ) {
        let robot = &sc.robot;
        let n = robot.links.len();
        assert_eq!(joints.len(), 2 * n, "one joint angle per link");
        for side in [Side::Right, Side::Left] {
            let s = side.sign();
            let first = if side == Side::Right { 0 } else { n };
            let mut joint = offset + Vec2::new(s * robot.shoulder[0], robot.shoulder[1]);
            let mut turn = 0.0f32;
            for (i, l) in robot.links.iter().enumerate() {
                let k = first + i;
                turn += s * joints[k];
                // The link's axis from its joint outward: (s, 0) turned by `turn`.
                let axis = s * Vec2::from_angle(turn);
                let pose = Pose::new(joint + 0.5 * l.length * axis, turn);
                self.put_link(sc, slot, k, pose, joints[k]);
                joint += l.length * axis;
            }
        }
        self.put_object(slot, offset, object);
    }

    /// Link `k` of env `slot` (right arm first) at `pose`, at rest, its motor holding
    /// `target` (hugging positive), its joint's impulses cleared.
    fn put_link(&mut self, sc: &Scenario, slot: usize, k: usize, pose: Pose, target: f32) {
        let n = sc.robot.links.len();
        let sign = if k < n { 1.0 } else { -1.0 };
        let spec = &sc.robot.links[k % n];
        let (body, _, jh) = self.envs[slot].links[k];
        let rb = &mut self.bodies[body];
        rb.set_position(pose, true);
        rb.set_linvel(Vector::ZERO, true);
        rb.set_angvel(0.0, true);
        if let Some(j) = self.joints.get_mut(jh, true) {
            j.impulses = Default::default();
            if let Some(rev) = j.data.as_revolute_mut() {
                // `+ 0.0` turns the left arm's −0 into +0: a zero target is exactly 0.
                rev.set_motor_position(sign * target + 0.0, spec.kp, spec.kd);
            }
        }
    }

    /// The object of env `slot` at `pose` (x, y, θ, torso frame), at rest.
    fn put_object(&mut self, slot: usize, offset: Vec2, pose: [f32; 3]) {
        let rb = &mut self.bodies[self.envs[slot].object];
        rb.set_position(
            Pose::new(offset + Vec2::new(pose[0], pose[1]), pose[2]),
            true,
        );
        rb.set_linvel(Vector::ZERO, true);
        rb.set_angvel(0.0, true);
    }

    /// Takes env `slot` out of the simulation for good (its episodes are used up): its
    /// bodies, colliders and joints are disabled where they stand, so that later steps of
    /// the world neither move them (no drift without table friction, into a neighbour's
    /// cell or anywhere) nor spend time on them. Poses stay readable.
    pub fn retire_env(&mut self, slot: usize) {
        let h = &self.envs[slot];
        let bodies = std::iter::once(h.torso.0)
            .chain(h.links.iter().map(|l| l.0))
            .chain(std::iter::once(h.object));
        for body in bodies {
            if let Some(rb) = self.bodies.get_mut(body) {
                rb.set_enabled(false);
            }
        }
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
            &SameEnvOnly,
            &(),
        );
    }
}

/// Origin of env slot `slot`'s cell: cells `env_spacing` apart on a square spiral around
/// the origin (slot 0 at the origin, slots 1–8 around it, 9–24 the next ring, …), so that
/// whatever K, the K envs of a world fill a square of side about √K cells centred on the
/// origin: coordinates stay within ⌈√K⌉/2 × `env_spacing` (160 m for K = 1024 at the
/// default 10 m), where f32 resolves 15 µm.
pub fn env_offset(sc: &Scenario, slot: usize) -> Vec2 {
    let (c, r) = env_cell(slot);
    sc.physics.env_spacing * Vec2::new(c as f32, r as f32)
}

/// (column, row) of slot `slot` on the square spiral of [`env_offset`].
pub fn env_cell(slot: usize) -> (i64, i64) {
    if slot == 0 {
        return (0, 0);
    }
    // Ring m holds the slots (2m − 1)² ..< (2m + 1)², four sides of 2m cells each.
    let m = (slot.isqrt() as i64 + 1) / 2;
    let t = slot as i64 - (2 * m - 1) * (2 * m - 1);
    let (side, k) = (t / (2 * m), t % (2 * m));
    match side {
        0 => (m, -m + 1 + k),
        1 => (m - 1 - k, m),
        2 => (-m, m - 1 - k),
        _ => (-m + 1 + k, -m),
    }
}
