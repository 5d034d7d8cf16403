//! The engine as a batch environment in Gymnasium's terms, for users who bring their
//! own learner.
//!
//! ```no_run
//! use wholearm::batch::BatchEnv;
//! use wholearm::scenario::Scenario;
//!
//! let sc = Scenario::load("scenarios/single_arm_small_box.ron").unwrap();
//! let mut env = BatchEnv::new(&sc, 8, 42, 1).unwrap();
//! let _obs = env.reset().to_vec();
//! let actions = vec![0u16; env.num_envs()];
//! for _ in 0..50 {
//!     let step = env.step(&actions);
//!     let _ = (step.rewards, step.terminated, step.truncated);
//! }
//! ```
//!
//! * **Observation**: per env, `obs_dim()` floats: the active joint angles (right arm
//!   first), the object's x, y and (unless the scenario drops it) θ wrapped into its
//!   period, then (with `features.time_left`) the share of the action budget left.
//!   Flat, env-major.
//! * **Action**: per env, an index in `0..num_actions()` (3^joints; 0 = every joint +Δ).
//! * **Step**: every env executes its action until its joints settle (or the step cap);
//!   `step` returns when every env has reached its next decision point.
//! * **Reward, termination**: the scenario's reward table. `terminated` is set for goal,
//!   object too far and arms touching, and for a time-out when the scenario makes it a
//!   failure state (`control.timeout: Failure`, the default, reward `rewards.timeout`);
//!   `truncated` for a time-out under `control.timeout: Truncate` (a time limit: the
//!   reward is the contact reward and a learner should bootstrap).
//! * **Auto-reset (next step)**: an env whose episode ended returns its final
//!   observation with `terminated`/`truncated` set; at the following `step` its action
//!   is ignored, it is reset to its next start, and it returns the new episode's first
//!   observation with reward 0 and both flags clear (Gymnasium's `NEXT_STEP` mode).
//!   [`BatchEnv::reset_envs`] resets chosen envs at once, without stepping any: right
//!   after a step, the envs it ended (`SAME_STEP`), or any the caller marks (`DISABLED`
//!   with `reset_mask`); the Python `VectorEnv` offers all three modes over it.
//! * **Starts**: env i starts at test point i mod 100, then cycles through the test
//!   points.
//! * **Rendering**: `scene(i)` is env i's current state as plain data (a
//!   [`SceneFrame`]: joint angles, link and object poses, contacts, closure, the last
//!   action, reward, return) over the fixed `geometry()`; the `wholearm-render` crate
//!   draws it (`render_env(&mut env, i, 400, 400)`: an RGB array for video recorders).
//!
//! The batch API drives the same pipeline as the CLI's policies. With `envs_per_world`
//! = 1 (recommended) every env's transitions are exactly its own; with K > 1, an env
//! that reached its decision point while a world-mate is still acting is stepped with
//! its motors holding until `step` returns.

use bevy_ecs::prelude::*;

use glam::Vec2;
use rapier2d::prelude::Pose;

use crate::front::scene::{capture, SceneFrame, SceneGeometry};
use crate::scenario::Scenario;
use crate::sim::components::{Arm, EnvState, Link, Object, Outcome, Phase};
use crate::sim::engine::{
    ActionBuffer, BatchCommand, Engine, EngineConfig, LearnerPlan, PolicyKind, ShardInfo,
    SimConfig, StartPlan,
};
use crate::sim::shard::ShardPhysics;
use crate::sim::systems::{begin_episode, state_vector};

/// Per-env information of a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// How the episode ended, if it did at this step.
    pub outcome: Option<Outcome>,
    /// Robot–object contact points at the decision point.
    pub contacts: u16,
    /// Whether those contacts are in force closure.
    pub closure: bool,
}

/// What `step` returns; slices are indexed by env.
#[derive(Debug)]
pub struct Step<'a> {
    /// Observations, `num_envs × obs_dim`.
    pub obs: &'a [f32],
    /// Rewards.
    pub rewards: &'a [f32],
    /// Terminal states (goal, too far, arms touch; time-out as a failure state).
    pub terminated: &'a [bool],
    /// Time-outs under `control.timeout: Truncate` (a time limit).
    pub truncated: &'a [bool],
    /// Per-env details.
    pub infos: &'a [StepInfo],
}

/// Whether an env of the shard whose world is `w` still has to reach its decision point.
fn busy(w: &World, q: &QueryState<&'static mut EnvState>) -> bool {
    q.iter_manual(w).any(|e| {
        matches!(
            e.phase,
            Phase::Decide
                | Phase::Acting
                | Phase::Deciding { .. }
                | Phase::Reset
                | Phase::Squeeze
                | Phase::Judging { .. }
                | Phase::Judged { .. }
        )
    })
}

/// A batch of grasping environments stepped together.
pub struct BatchEnv {
    engine: Engine,
    queries: Vec<QueryState<&'static mut EnvState>>,
    obs_dim: usize,
    obs: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    infos: Vec<StepInfo>,
    /// No step taken since construction: the first `reset` keeps the first starts.
    fresh: bool,
    /// The scenario's time-out semantics.
    timeout: crate::scenario::TimeoutMode,
    /// Physics steps of each env's current episode.
    episode_steps: Vec<u32>,
    /// The scenario's fixed scene.
    geometry: SceneGeometry,
    /// Asynchronous mode ([`BatchEnv::send`], [`BatchEnv::recv`]).
    pool: AsyncPool,
}

/// The asynchronous mode's book-keeping, per env.
#[derive(Debug, Default)]
struct AsyncPool {
    /// The action sent and not yet run ([`ActionBuffer::HOLD`]: none).
    sent: Vec<u16>,
    /// Reached its decision point and not yet returned by `recv`.
    ready: Vec<bool>,
    /// The env's own simulated time, in physics steps: when its last action ended.
    clock: Vec<u64>,
    /// Its episode's physics steps when its action was released.
    steps_at_release: Vec<u32>,
    /// Whether its episode had ended when the action was sent (the action resets it).
    resetting: Vec<bool>,
    /// The ids `recv` returns.
    out: Vec<usize>,
    /// Per shard: whether `recv` releases one of its envs.
    shard_sent: Vec<bool>,
}

/// What [`BatchEnv::recv`] returns: the ids of the envs it hands back, and the batch's
/// buffers, indexed by env (read them at `ids`).
#[derive(Debug)]
pub struct Received<'a> {
    /// The envs whose results these are, earliest first.
    pub ids: &'a [usize],
    /// Every env's latest results; the rows of `ids` are this call's.
    pub step: Step<'a>,
}

impl BatchEnv {
    /// Builds `num_envs` environments of `scenario` with random streams from `seed`,
    /// `envs_per_world` to a physics world.
    pub fn new(
        scenario: &Scenario,
        num_envs: usize,
        seed: u64,
        envs_per_world: usize,
    ) -> anyhow::Result<BatchEnv> {
        let plan = StartPlan::cycle(
            scenario.test_region.starts(scenario.test_region.rotation),
            num_envs,
        );
        BatchEnv::with_plan(scenario, plan, seed, envs_per_world)
    }

    /// Builds one env per entry of `plan.first` with the starts (and, when given, the
    /// random streams) of `plan`; episodes are unbounded whatever the plan says (the
    /// batch API auto-resets). `BatchEnv::new` is `with_plan` over the test points.
    pub fn with_plan(
        scenario: &Scenario,
        mut plan: StartPlan,
        seed: u64,
        envs_per_world: usize,
    ) -> anyhow::Result<BatchEnv> {
        anyhow::ensure!(
            !plan.first.is_empty() && !plan.starts.is_empty(),
            "a batch needs at least one env and one start"
        );
        plan.episodes_per_env = None;
        let num_envs = plan.first.len();
        let mut engine = Engine::new(
            scenario,
            EngineConfig {
                envs_per_world,
                seed,
                threads: 0,
                policy: PolicyKind::External,
                plan,
                record_episodes: false,
                learners: LearnerPlan::None,
            },
        )?;
        let queries = engine
            .shards
            .iter_mut()
            .map(|s| QueryState::new(&mut s.world))
            .collect();
        let obs_dim = scenario.state_dim();
        let mut env = BatchEnv {
            engine,
            queries,
            obs_dim,
            obs: vec![0.0; num_envs * obs_dim],
            rewards: vec![0.0; num_envs],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
            infos: vec![StepInfo::default(); num_envs],
            fresh: true,
            timeout: scenario.control.timeout,
            episode_steps: vec![0; num_envs],
            geometry: SceneGeometry::new(scenario)?,
            pool: AsyncPool {
                sent: vec![ActionBuffer::HOLD; num_envs],
                ready: vec![false; num_envs],
                clock: vec![0; num_envs],
                steps_at_release: vec![0; num_envs],
                resetting: vec![false; num_envs],
                out: Vec::with_capacity(num_envs),
                shard_sent: Vec::new(),
            },
        };
        env.gather();
        Ok(env)
    }

    /// Number of environments.
    pub fn num_envs(&self) -> usize {
        self.rewards.len()
    }

    /// Length of one observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Number of actions.
    pub fn num_actions(&self) -> usize {
        self.engine.step_params().actions
    }

    /// Env `env`'s current observation (its row of the last `reset`/`step`).
    ///
    /// # Panics
    /// If `env` is not below [`BatchEnv::num_envs`].
    pub fn obs_of(&self, env: usize) -> &[f32] {
        &self.obs[env * self.obs_dim..(env + 1) * self.obs_dim]
    }

    /// The engine underneath (statistics, stage times).
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// The fixed parts of the scene (torso, object outline, table, test region): what
    /// [`BatchEnv::scene`] frames are drawn over.
    pub fn geometry(&self) -> &SceneGeometry {
        &self.geometry
    }

    /// Env `env`'s current state as a scene frame ([`crate::front::scene::capture`]): joint
    /// angles, link and object poses, the contacts of its last physics step with their
    /// closure verdict, the last action, reward and return so far; `step` counts the
    /// physics steps of its current episode. Nothing is stepped or changed (`&mut`
    /// only for the ECS queries).
    ///
    /// # Panics
    /// If `env` is not below [`BatchEnv::num_envs`].
    pub fn scene(&mut self, env: usize) -> SceneFrame {
        assert!(env < self.num_envs(), "env {env} of {}", self.num_envs());
        let k = self.engine.config().k;
        let world = &mut self.engine.shards[env / k].world;
        capture(world, env % k, self.episode_steps[env])
    }

    /// Resets every env and returns the observations: right after [`BatchEnv::new`] the
    /// envs are at their first starts (env i at test point i); later, each env moves on to
    /// its next start.
    pub fn reset(&mut self) -> &[f32] {
        self.pool.sent.fill(ActionBuffer::HOLD);
        self.pool.ready.fill(false);
        if self.fresh {
            self.gather();
            return &self.obs;
        }
        for shard in &mut self.engine.shards {
            *shard.world.resource_mut::<BatchCommand>() = BatchCommand::ResetAll;
        }
        self.engine.tick();
        self.gather();
        &self.obs
    }

    /// Every env's observation (`num_envs × obs_dim`), as of the last call.
    pub fn obs_of_all(&self) -> &[f32] {
        &self.obs
    }

    /// Every env's latest results: the last `step`'s, or those `recv` has gathered.
    pub fn last_step(&self) -> Step<'_> {
        Step {
            obs: &self.obs,
            rewards: &self.rewards,
            terminated: &self.terminated,
            truncated: &self.truncated,
            infos: &self.infos,
        }
    }

    /// Starts the asynchronous mode (in the manner of EnvPool): resets every env
    /// ([`BatchEnv::reset`]) and makes all of them ready, at simulated time 0, so that
    /// the next [`BatchEnv::recv`] returns the first of them.
    pub fn async_reset(&mut self) {
        self.reset();
        let p = &mut self.pool;
        p.sent.fill(ActionBuffer::HOLD);
        p.ready.fill(true);
        p.clock.fill(0);
    }

    /// Gives `actions[j]` to env `env_ids[j]` (asynchronous mode): each must be an env
    /// that [`BatchEnv::recv`] (or [`BatchEnv::async_reset`]) has handed back since it
    /// last acted. Nothing runs until the next `recv`. An env whose episode ended is
    /// reset by its action instead (next-step autoreset, the action ignored). Refuses,
    /// before anything is sent, ids out of range or repeated, an env in flight or with a
    /// result not yet received, and lengths that differ.
    pub fn send(&mut self, actions: &[u16], env_ids: &[usize]) -> anyhow::Result<()> {
        let n = self.num_envs();
        anyhow::ensure!(
            actions.len() == env_ids.len(),
            "send: {} actions for {} env ids",
            actions.len(),
            env_ids.len()
        );
        for (j, &i) in env_ids.iter().enumerate() {
            anyhow::ensure!(i < n, "send: env id {i} out of range (num_envs {n})");
            anyhow::ensure!(!env_ids[..j].contains(&i), "send: env id {i} given twice");
            anyhow::ensure!(
                self.pool.sent[i] == ActionBuffer::HOLD,
                "send: env {i} is in flight (its action was sent and not yet received)"
            );
            anyhow::ensure!(
                !self.pool.ready[i],
                "send: env {i} has a result waiting: recv it first"
            );
        }
        let top = self.num_actions() as u16 - 1;
        for (&a, &i) in actions.iter().zip(env_ids) {
            self.pool.sent[i] = a.min(top);
        }
        Ok(())
    }

    /// Runs the envs sent actions to their next decision points and hands back up to
    /// `batch_size` ready envs (asynchronous mode), those whose simulated time is
    /// earliest first (ties by env id): every env keeps its own clock, advanced by the
    /// physics steps of each of its actions, so the order is the one a pool of envs
    /// running side by side in real time would report, and it depends only on the calls
    /// made. Envs ready but beyond `batch_size` are handed back by later calls. With one
    /// env per world each env's trajectory depends on its own actions alone, so a
    /// sequence of `send`/`recv` calls gives the same results as the same actions
    /// through `step`. Returns no ids when no env is ready or in flight.
    pub fn recv(&mut self, batch_size: usize) -> Received<'_> {
        self.fresh = false;
        if self.pool.sent.iter().any(|&a| a != ActionBuffer::HOLD) {
            // Release the sent envs; note where each starts.
            self.pool.shard_sent.clear();
            for (shard, q) in self.engine.shards.iter_mut().zip(&mut self.queries) {
                for e in q.iter(&shard.world) {
                    let i = e.index as usize;
                    if self.pool.sent[i] != ActionBuffer::HOLD {
                        self.pool.steps_at_release[i] = e.env_steps;
                        self.pool.resetting[i] = matches!(e.phase, Phase::Ended(_));
                    }
                }
                let first = shard.world.resource::<ShardInfo>().first_env as usize;
                let len = shard.world.resource::<ShardInfo>().len as usize;
                let mine = &self.pool.sent[first..first + len];
                let any = mine.iter().any(|&a| a != ActionBuffer::HOLD);
                self.pool.shard_sent.push(any);
                if any {
                    shard.world.resource_mut::<ActionBuffer>().0[..len].copy_from_slice(mine);
                    *shard.world.resource_mut::<BatchCommand>() = BatchCommand::ReleaseMarked;
                }
            }
            // Only the shards with an env sent an action need a tick.
            let queries = &self.queries;
            let sent = &self.pool.shard_sent;
            self.engine
                .run_each_until(|i| u64::from(sent[i]), |i, world| !busy(world, &queries[i]));
            for (shard, q) in self.engine.shards.iter_mut().zip(&mut self.queries) {
                for e in q.iter(&shard.world) {
                    let i = e.index as usize;
                    if self.pool.sent[i] == ActionBuffer::HOLD {
                        continue;
                    }
                    let took = if self.pool.resetting[i] {
                        0
                    } else {
                        e.env_steps.saturating_sub(self.pool.steps_at_release[i])
                    };
                    self.pool.clock[i] += u64::from(took);
                    self.pool.ready[i] = true;
                }
            }
            self.pool.sent.fill(ActionBuffer::HOLD);
            self.gather();
        }
        let p = &mut self.pool;
        p.out.clear();
        p.out.extend((0..p.ready.len()).filter(|&i| p.ready[i]));
        let clock = &p.clock;
        p.out.sort_by_key(|&i| (clock[i], i));
        p.out.truncate(batch_size);
        for &i in &p.out {
            p.ready[i] = false;
        }
        Received {
            ids: &self.pool.out,
            step: self.last_step(),
        }
    }

    /// Sends the envs marked in `mask` to their next episode, at their next start, ended
    /// or not, and returns the observations: a marked env's is its new episode's first,
    /// every other entry is unchanged. No env is stepped (no world moves), and the last
    /// step's rewards, flags and infos stay as they were, so a caller can read a final
    /// step and reset the envs it ended (Gymnasium's same-step autoreset) or reset the
    /// envs it chooses (`reset_mask`). The next [`BatchEnv::step`] takes every env's
    /// action, a reset env's first included. A marked env goes through the same reset as
    /// next-step autoreset gives it, so with one env per world its trajectory under a
    /// given action sequence is the same either way.
    ///
    /// # Panics
    /// If `mask.len()` differs from [`BatchEnv::num_envs`].
    pub fn reset_envs(&mut self, mask: &[bool]) -> &[f32] {
        assert_eq!(mask.len(), self.num_envs(), "one mask entry per env");
        self.fresh = false;
        for shard in &mut self.engine.shards {
            let first = shard.world.resource::<ShardInfo>().first_env as usize;
            let len = shard.world.resource::<ShardInfo>().len as usize;
            shard.world.resource_mut::<ActionBuffer>().0[..len]
                .iter_mut()
                .zip(&mask[first..first + len])
                .for_each(|(b, &m)| *b = u16::from(m));
            *shard.world.resource_mut::<BatchCommand>() = BatchCommand::ResetMarked;
        }
        self.engine.tick();
        let d = self.obs_dim;
        for (shard, q) in self.engine.shards.iter_mut().zip(&mut self.queries) {
            for e in q.iter(&shard.world) {
                let i = e.index as usize;
                if mask[i] {
                    self.obs[i * d..(i + 1) * d].copy_from_slice(&e.obs[..d]);
                    self.episode_steps[i] = 0;
                }
            }
        }
        &self.obs
    }

    /// Applies one action per env and runs until every env reaches its next decision.
    ///
    /// # Panics
    /// If `actions.len()` differs from [`BatchEnv::num_envs`].
    pub fn step(&mut self, actions: &[u16]) -> Step<'_> {
        assert_eq!(actions.len(), self.num_envs(), "one action per env");
        self.fresh = false;
        let n_actions = self.num_actions() as u16;
        for shard in &mut self.engine.shards {
            let first = shard.world.resource::<ShardInfo>().first_env as usize;
            let len = shard.world.resource::<ShardInfo>().len as usize;
            shard.world.resource_mut::<ActionBuffer>().0[..len]
                .iter_mut()
                .zip(&actions[first..first + len])
                .for_each(|(b, &a)| *b = a.min(n_actions - 1));
            *shard.world.resource_mut::<BatchCommand>() = BatchCommand::Release;
        }
        // The first tick releases the envs (the act stage); then every env runs to its
        // next decision, each shard on its own.
        let queries = &self.queries;
        self.engine
            .run_each_until(|_| 1, |i, world| !busy(world, &queries[i]));
        self.gather();
        self.last_step()
    }

    /// Sets env `env` to a given state and begins an episode there: the robot at
    /// `joints` (rad, hugging positive, right arm from the shoulder then the left), at
    /// rest, each motor holding its angle, the object at `object` (x, y, θ, torso frame)
    /// at rest, `actions_taken` actions already spent of the episode's budget, return 0.
    /// The next [`BatchEnv::step`] acts from there. Refuses (and leaves the env as it
    /// was) what [`crate::front::probe::check_joints`] and [`crate::front::probe::check_object`]
    /// refuse; an object overlapping the robot is the caller's to check
    /// ([`crate::front::probe::Probe::judge`]).
    ///
    /// # Panics
    /// If `env` is not below [`BatchEnv::num_envs`].
    pub fn place(
        &mut self,
        env: usize,
        joints: &[f32],
        object: [f32; 3],
        actions_taken: u32,
    ) -> Result<(), crate::scenario::FieldError> {
        assert!(env < self.num_envs(), "env {env} of {}", self.num_envs());
        let k = self.engine.config().k;
        let (shard, slot) = (env / k, env % k);
        let world = &mut self.engine.shards[shard].world;
        let sc = world.resource::<SimConfig>().scenario.clone();
        crate::front::probe::check_joints(&sc, joints)?;
        let object = crate::front::probe::check_object(&sc, &object)?;
        let per_env = world.resource::<SimConfig>().links_per_env;
        let offset = world.resource::<ShardPhysics>().envs[slot].offset;
        let (object_body, local_com) = {
            let mut physics = world.resource_mut::<ShardPhysics>();
            physics.place_env(&sc, slot, offset, joints, object);
            let body = physics.envs[slot].object;
            (body, physics.bodies[body].local_center_of_mass())
        };
        let mut links = world.query::<&mut Link>();
        for (link, &a) in links
            .iter_mut(world)
            .skip(slot * per_env)
            .take(per_env)
            .zip(joints)
        {
            let mut link = link;
            link.angle = a;
            link.velocity = 0.0;
            link.target = a;
            link.target_dirty = false;
        }
        let pose = Pose::new(Vec2::new(object[0], object[1]), object[2]);
        let mut objects = world.query::<&mut Object>();
        if let Some(mut obj) = objects.iter_mut(world).nth(slot) {
            debug_assert_eq!(obj.body, object_body);
            obj.pose = object;
            obj.com = pose * local_com;
            obj.speed = 0.0;
        }
        let active: Vec<f32> = {
            let arms = Arm::of_env(world, slot);
            let mut links = world.query::<&Link>();
            links
                .iter(world)
                .skip(slot * per_env)
                .take(per_env)
                .enumerate()
                .filter(|&(k, _)| Arm::drives(&arms, k))
                .map(|(_, l)| l.angle)
                .collect()
        };
        let obs = state_vector(&sc, active.into_iter(), object, actions_taken);
        let q = &mut self.queries[shard];
        if let Some(mut e) = q.iter_mut(world).nth(slot) {
            begin_episode(&mut e, obs, object, true);
            e.actions_taken = actions_taken;
        }
        self.episode_steps[env] = 0;
        self.gather();
        Ok(())
    }

    fn gather(&mut self) {
        let d = self.obs_dim;
        for (shard, q) in self.engine.shards.iter_mut().zip(&mut self.queries) {
            for e in q.iter(&shard.world) {
                let i = e.index as usize;
                self.obs[i * d..(i + 1) * d].copy_from_slice(&e.obs[..d]);
                let outcome = match e.phase {
                    Phase::Ended(outcome) => Some(outcome),
                    _ => None,
                };
                self.rewards[i] = e.reward;
                let mode = self.timeout;
                self.terminated[i] = outcome.is_some_and(|o| o.is_terminal(mode));
                self.truncated[i] = outcome.is_some_and(|o| !o.is_terminal(mode));
                self.infos[i] = StepInfo {
                    outcome,
                    contacts: e.contact_count,
                    closure: e.closure,
                };
                // A new episode has taken no action; otherwise this step added one.
                self.episode_steps[i] = if e.actions_taken == 0 {
                    0
                } else {
                    self.episode_steps[i] + e.steps_in_action
                };
            }
        }
    }
}
