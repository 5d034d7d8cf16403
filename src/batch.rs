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

use crate::components::{EnvState, Outcome, Phase};
use crate::engine::{
    ActionBuffer, Engine, EngineConfig, LearnerPlan, PolicyKind, ShardInfo, StartPlan,
};
use crate::eval::test_starts;
use crate::scenario::Scenario;
use crate::scene::{capture, SceneFrame, SceneGeometry};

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
            test_starts(scenario, scenario.test_region.rotation),
            num_envs,
        );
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

    /// The engine underneath (statistics, stage times).
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// The fixed parts of the scene (torso, object outline, table, test region): what
    /// [`BatchEnv::scene`] frames are drawn over.
    pub fn geometry(&self) -> &SceneGeometry {
        &self.geometry
    }

    /// Env `env`'s current state as a scene frame ([`crate::scene::capture`]): joint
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
        if self.fresh {
            self.gather();
            return &self.obs;
        }
        for (shard, q) in self.engine.shards.iter_mut().zip(&mut self.queries) {
            for mut e in q.iter_mut(&mut shard.world) {
                if e.phase != Phase::Idle {
                    e.phase = Phase::Reset;
                }
            }
        }
        self.engine.tick();
        self.gather();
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
        for (shard, q) in self.engine.shards.iter_mut().zip(&mut self.queries) {
            let first = shard.world.resource::<ShardInfo>().first_env as usize;
            let len = shard.world.resource::<ShardInfo>().len as usize;
            shard.world.resource_mut::<ActionBuffer>().0[..len]
                .iter_mut()
                .zip(&actions[first..first + len])
                .for_each(|(b, &a)| *b = a.min(n_actions - 1));
            for mut e in q.iter_mut(&mut shard.world) {
                match e.phase {
                    Phase::Waiting => e.phase = Phase::Decide,
                    Phase::Ended(_) => e.phase = Phase::Reset,
                    _ => {}
                }
            }
        }
        let busy = |w: &World, q: &QueryState<&'static mut EnvState>| {
            q.iter_manual(w).any(|e| {
                matches!(
                    e.phase,
                    Phase::Decide | Phase::Acting | Phase::Deciding { .. } | Phase::Reset
                )
            })
        };
        loop {
            let any = self
                .engine
                .shards
                .iter()
                .zip(&self.queries)
                .any(|(s, q)| busy(&s.world, q));
            if !any {
                break;
            }
            self.engine.run_ticks(1);
        }
        self.gather();
        Step {
            obs: &self.obs,
            rewards: &self.rewards,
            terminated: &self.terminated,
            truncated: &self.truncated,
            infos: &self.infos,
        }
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
