//! The bare rapier loop: the pipeline's worlds stepped without the ECS, contact reading,
//! closure test or learning.
//!
//! Every rule it applies is the pipeline's own function, called on the same [`Link`]
//! values with the same [`StepParams`]: the random action ([`StepParams::random_action`]
//! from the env's stream [`env_rng`]), its joint targets ([`StepParams::set_arm_targets`]),
//! the motors ([`drive_motors`]), the table friction ([`TableFriction::apply`], which
//! leaves objects at rest unmodified), the end of an action ([`StepParams::settled`] or
//! the step cap) and the reset ([`ShardPhysics::reset_env`]) after `action_cap` actions.
//! So for the same random actions it steps the same worlds the same way, bit for bit, as
//! long as the pipeline ends episodes only at the action cap (it also ends them at
//! closure, arms touching or too far).
//!
//! [`TableFriction::apply`]: wholearm::step::TableFriction::apply

use glam::Vec2;
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::RigidBodyHandle;
use rayon::prelude::*;

use wholearm::components::{Arm, Link};
use wholearm::engine::{env_links, env_rng, StartPlan};
use wholearm::scenario::object_props;
use wholearm::scenario::Scenario;
use wholearm::shard::{Layout, ShardPhysics};
use wholearm::step::{drive_motors, StepParams};

/// One env of the bare loop.
#[derive(Debug, Clone)]
struct BareEnv {
    index: usize,
    offset: Vec2,
    object: RigidBodyHandle,
    rng: ChaCha8Rng,
    need_action: bool,
    steps_in_action: u32,
    actions_taken: u32,
    start_cursor: u32,
}

/// One rapier world of K envs, stepped without the ECS.
pub(crate) struct BareShard {
    pub(crate) phys: ShardPhysics,
    envs: Vec<BareEnv>,
    /// `links_per_env` links per env, env-major (as the pipeline's link table).
    links: Vec<Link>,
    env_steps: u64,
    decisions: u64,
    episodes: u64,
}

/// What every shard of the bare loop reads.
struct BareParams {
    /// The scenario (for [`ShardPhysics::reset_env`]).
    sc: Scenario,
    plan: StartPlan,
    step: StepParams,
    /// The arms of every env (the same for all).
    arms: [Arm; 2],
}

/// The bare rapier loop: every shard of the packing, and what they read.
pub(crate) struct BareLoop {
    pub(crate) shards: Vec<BareShard>,
    p: BareParams,
}

impl BareLoop {
    /// The worlds of `plan`'s envs, `k` per world as the engine packs them, each env's
    /// random stream from `seed` as the engine's.
    pub(crate) fn new(sc: &Scenario, plan: &StartPlan, k: usize, seed: u64) -> BareLoop {
        let envs = plan.first.len();
        let p = BareParams {
            sc: sc.clone(),
            plan: plan.clone(),
            step: StepParams::new(sc, &object_props(sc)),
            arms: Arm::pair(sc),
        };
        let shards = (0..envs.div_ceil(k))
            .map(|sh| {
                let first = sh * k;
                let count = k.min(envs - first);
                let starts: Vec<[f32; 3]> =
                    (first..first + count).map(|e| plan.start(e, 0)).collect();
                let phys = ShardPhysics::build(sc, count, &starts, Layout::for_envs_per_world(k));
                let mut links = Vec::with_capacity(count * p.step.links_per_env());
                let mut benvs = Vec::with_capacity(count);
                for (slot, h) in phys.envs.iter().enumerate() {
                    links.extend(env_links(sc, h));
                    let e = first + slot;
                    benvs.push(BareEnv {
                        index: e,
                        offset: h.offset,
                        object: h.object,
                        rng: env_rng(seed, e as u64),
                        need_action: true,
                        steps_in_action: 0,
                        actions_taken: 0,
                        start_cursor: 1,
                    });
                }
                BareShard {
                    phys,
                    envs: benvs,
                    links,
                    env_steps: 0,
                    decisions: 0,
                    episodes: 0,
                }
            })
            .collect();
        BareLoop { shards, p }
    }

    /// Runs `steps` physics steps in every shard, shards in parallel on `pool`.
    pub(crate) fn run(&mut self, pool: &rayon::ThreadPool, steps: u64) {
        let p = &self.p;
        let shards = &mut self.shards;
        pool.install(|| {
            shards.par_iter_mut().for_each(|s| {
                for _ in 0..steps {
                    s.step(p);
                }
            })
        });
    }

    /// Env steps, decisions and episodes so far, summed over shards.
    pub(crate) fn counts(&self) -> [u64; 3] {
        self.shards.iter().fold([0; 3], |a, s| {
            [a[0] + s.env_steps, a[1] + s.decisions, a[2] + s.episodes]
        })
    }
}

impl BareShard {
    /// One physics step of the shard.
    fn step(&mut self, p: &BareParams) {
        self.before_step(p);
        self.phys.step();
        self.after_step(p);
    }

    /// What the pipeline's act, pd_control and table_friction stages do before a step:
    /// new actions and their targets, the changed targets to the motors, friction.
    fn before_step(&mut self, p: &BareParams) {
        let lpe = p.step.links_per_env();
        for (env, links) in self.envs.iter_mut().zip(self.links.chunks_mut(lpe)) {
            if env.need_action {
                env.need_action = false;
                env.steps_in_action = 0;
                let a = p.step.random_action(&mut env.rng);
                p.step.set_arm_targets(&p.arms, links, a);
            }
        }
        drive_motors(&mut self.phys.joints, &mut self.links);
        for env in &self.envs {
            p.step.table.apply(&mut self.phys.bodies, env.object);
        }
    }

    /// After a step: the active joints' angles, the actions that ended, and a reset
    /// after `action_cap` actions.
    fn after_step(&mut self, p: &BareParams) {
        self.env_steps += self.envs.len() as u64;
        let lpe = p.step.links_per_env();
        let phys = &mut self.phys;
        for (slot, (env, links)) in self
            .envs
            .iter_mut()
            .zip(self.links.chunks_mut(lpe))
            .enumerate()
        {
            for l in Arm::active_links_mut(&p.arms, links) {
                if let Some((angle, _)) = phys.joint_angle(l.joint) {
                    l.angle = l.side.sign() * angle;
                }
            }
            env.steps_in_action += 1;
            if !(p.step.settled(&p.arms, links) || env.steps_in_action >= p.step.step_cap) {
                continue;
            }
            self.decisions += 1;
            env.actions_taken += 1;
            env.need_action = true;
            if env.actions_taken >= p.step.action_cap {
                self.episodes += 1;
                env.actions_taken = 0;
                let start = p.plan.start(env.index, env.start_cursor);
                env.start_cursor = env.start_cursor.wrapping_add(1);
                phys.reset_env(&p.sc, slot, env.offset, start);
                // As the pipeline's reset stage.
                for l in links.iter_mut() {
                    l.angle = 0.0;
                    l.velocity = 0.0;
                    l.target = 0.0;
                    l.target_dirty = false;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier2d::prelude::RigidBodySet;
    use wholearm::components::Outcome;
    use wholearm::engine::{Engine, EngineConfig, LearnerPlan, PolicyKind};

    fn scenario(name: &str) -> Scenario {
        Scenario::bundled(name).expect("bundled scenario")
    }

    const SCENARIOS: [&str; 2] = ["dual_arm_large_box.ron", "single_arm_small_box.ron"];

    /// Whether rapier has `body` in its set of bodies modified since the last step (the
    /// flag is private; the body's `Debug` shows it).
    fn marked_modified(bodies: &RigidBodySet, body: RigidBodyHandle) -> bool {
        format!("{:?}", bodies[body]).contains("IN_MODIFIED_SET")
    }

    #[test]
    fn bare_loop_leaves_objects_at_rest_unmodified() {
        // The drift this guards against: the bare loop took `&mut bodies[object]` for
        // every object at every step, which marks each one modified and makes rapier
        // rebuild its active set, while the pipeline's friction stage only reads objects
        // at rest. Nothing touches the objects in the first steps: they rest.
        for name in SCENARIOS {
            let sc = scenario(name);
            let plan = StartPlan::cycle(sc.test_region.starts(sc.test_region.rotation), 8);
            let mut bare = BareLoop::new(&sc, &plan, 4, 0);
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            bare.run(&pool, 2);
            let p = &bare.p;
            let mut resting = 0;
            for shard in &mut bare.shards {
                shard.before_step(p);
                for env in &shard.envs {
                    let rb = &shard.phys.bodies[env.object];
                    if rb.linvel() == rapier2d::prelude::Vector::ZERO && rb.angvel() == 0.0 {
                        resting += 1;
                        assert!(
                            !marked_modified(&shard.phys.bodies, env.object),
                            "{name}: env {}'s resting object was marked modified",
                            env.index
                        );
                    }
                }
            }
            assert_eq!(resting, 8, "{name}: every object still rests");
        }
    }

    #[test]
    fn bare_loop_steps_the_worlds_exactly_as_the_pipeline() {
        // The random policy draws the same actions from the same per-env streams in both;
        // every rule is the same function. Each env's object and joints must match bit
        // for bit at every step until the pipeline ends one of its episodes otherwise
        // than at the action cap (K = 4: a packed env's trajectory does not depend on
        // its neighbours, ARCHITECTURE.md "Packed worlds that stay exact"). The objects
        // start just in front of the stretched arms, so that random joint motions push
        // them and the table friction works.
        for name in SCENARIOS {
            let sc = scenario(name);
            let (envs, k, seed) = (8, 4, 3);
            let wholearm::scenario::Shape::Box {
                half_extents: [_, h],
            } = sc.object.shape
            else {
                panic!("reference objects are boxes");
            };
            let starts = [0.45f32, 0.7, -0.5, -0.75]
                .iter()
                .map(|&x| [x, h + 0.07, 0.0])
                .collect();
            let plan = StartPlan::cycle(starts, envs);
            let mut engine = Engine::new(
                &sc,
                EngineConfig {
                    envs_per_world: k,
                    seed,
                    threads: 1,
                    policy: PolicyKind::Random,
                    plan: plan.clone(),
                    record_episodes: true,
                    learners: LearnerPlan::None,
                },
            )
            .unwrap();
            let mut bare = BareLoop::new(&sc, &plan, k, seed);
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            let mut followed = vec![true; envs];
            let (mut compared, mut moving) = (0u64, 0u64);
            let mut timeouts = 0;
            for tick in 1..=1500u32 {
                engine.tick();
                bare.run(&pool, 1);
                for r in engine.drain_episodes() {
                    if r.outcome == Outcome::Timeout {
                        timeouts += 1;
                    } else {
                        followed[r.env as usize] = false;
                    }
                }
                for (sh, (es, bs)) in engine.shards.iter().zip(&bare.shards).enumerate() {
                    let ep = es.world.resource::<ShardPhysics>();
                    for (slot, (he, hb)) in ep.envs.iter().zip(&bs.phys.envs).enumerate() {
                        let e = sh * k + slot;
                        if !followed[e] {
                            continue;
                        }
                        let (oe, ob) = (&ep.bodies[he.object], &bs.phys.bodies[hb.object]);
                        assert_eq!(
                            (
                                oe.translation(),
                                oe.rotation().angle(),
                                oe.linvel(),
                                oe.angvel()
                            ),
                            (
                                ob.translation(),
                                ob.rotation().angle(),
                                ob.linvel(),
                                ob.angvel()
                            ),
                            "{name}: env {e}'s object differs at tick {tick}"
                        );
                        for (le, lb) in he.links.iter().zip(&hb.links) {
                            assert_eq!(
                                ep.joint_angle(le.2),
                                bs.phys.joint_angle(lb.2),
                                "{name}: env {e}'s joints differ at tick {tick}"
                            );
                        }
                        compared += 1;
                        moving += (ob.linvel() != rapier2d::prelude::Vector::ZERO) as u64;
                    }
                }
            }
            let [_, decisions, _] = bare.counts();
            eprintln!(
                "{name}: {compared} env-steps compared ({moving} with the object sliding), \
                 {timeouts} time-outs, {decisions} bare decisions, envs followed to the end \
                 {followed:?}"
            );
            assert!(
                moving >= 100,
                "{name}: the objects hardly moved ({moving} env-steps)"
            );
            assert!(timeouts > 0, "{name}: no episode reached the action cap");
            assert!(
                compared >= 2000,
                "{name}: only {compared} env-steps compared"
            );
        }
    }
}
