//! The engine: an ECS world of many grasping environments and the tick schedule that
//! advances them.
//!
//! Data flow: start plan → envs spawned in shards of K, each shard its own ECS world
//! holding one rapier world → rayon runs every shard's tick schedule ([`crate::sim::systems`])
//! many ticks in a row while the shard is hot (one physics step per tick for every
//! acting env, the decision stages for the envs whose action just ended) → episode
//! records and run statistics, gathered across shards.
//!
//! Results depend on (scenario, seed, number of envs, start plan) and never on the
//! number of threads: every env has its own random stream derived from (seed, env
//! index), shards are independent worlds, and everything order-dependent (shared
//! learner updates, episode logs) is merged in env order. Up to
//! [`EXACT_ENVS_PER_WORLD`] envs per world they do not depend on K either: every env
//! runs bit for bit as in a world of its own (ARCHITECTURE.md, "Packed worlds that stay
//! exact"); beyond, an env's last bits depend on its cell and its world-mates.

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::Schedule;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

use crate::learner::Sarsa;

use crate::scenario::object_props;
use crate::scenario::{FieldError, Scenario};
use crate::sim::components::*;
use crate::sim::episode::{EpisodePhysics, TableFriction};
use crate::sim::hold::GraspCheck;
use crate::sim::noise::{draw_episode, perturb_state};
use crate::sim::shard::{Layout, ShardPhysics};
use crate::sim::step::StepParams;
use crate::sim::systems::{
    build_collect_schedule, build_learn_schedule, build_schedule, StageClock,
};

pub use crate::sim::shard::EXACT_ENVS_PER_WORLD;

pub use crate::sim::components::start_state;
pub use crate::sim::plan::*;
pub use crate::sim::resources::*;
pub use crate::sim::systems::StageTimes;

/// One shard: an ECS world of K envs and its tick schedule.
pub struct ShardWorld {
    /// The shard's ECS world (its rapier world is the [`ShardPhysics`] resource).
    pub world: World,
    schedule: Schedule,
    /// With shared learners ([`LearnerPlan::Shared`]): `schedule` is the tick up to the
    /// reward stage and this the rest, run with the learners moved in.
    learn: Option<Schedule>,
}

impl ShardWorld {
    /// The learner part of a tick ([`crate::sim::systems::build_learn_schedule`]) with the
    /// engine's shared learners `shared` moved into the shard's [`Learners`] for it: once
    /// per [`LearnSegment`], so that the learners see the updates and first actions of
    /// the tick in the order a world of one env each gives them, whatever K.
    fn learn_with(&mut self, shared: &mut Vec<LearnerSlot>) {
        let Some(learn) = self.learn.as_mut() else {
            return;
        };
        if self.world.resource::<Live>().0 == 0 {
            return;
        }
        let len = self.world.resource::<ShardInfo>().len as usize;
        let mut slots = self.world.resource_mut::<Learners>();
        std::mem::swap(&mut slots.bypass_change_detection().0, shared);
        loop {
            learn.run(&mut self.world);
            let mut seg = self.world.resource_mut::<LearnSegment>();
            if seg.end >= len {
                *seg = LearnSegment::ALL;
                break;
            }
            seg.start = seg.end;
        }
        let mut slots = self.world.resource_mut::<Learners>();
        std::mem::swap(&mut slots.bypass_change_detection().0, shared);
    }

    /// Runs `n` ticks, stopping early once every env of the shard is idle.
    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            if self.world.resource::<Live>().0 == 0 {
                return;
            }
            if let Some(c) = self.world.check_change_ticks() {
                self.schedule.check_change_ticks(c);
            }
            self.schedule.run(&mut self.world);
        }
    }
}

/// The engine: every shard, and the one thread pool that runs them.
pub struct Engine {
    /// The shards, in env order.
    pub shards: Vec<ShardWorld>,
    sim: SimConfig,
    step: StepParams,
    pool: rayon::ThreadPool,
    /// The learners of a [`LearnerPlan::Shared`] plan, between their visits to the
    /// shards, in groups of independent shards (empty otherwise).
    shared: Vec<LearnerGroup>,
}

/// Shared learners ([`LearnerPlan::Shared`]) used by the envs of a run of consecutive
/// shards and by no other shard: groups learn in parallel, the shards of a group one
/// after another.
struct LearnerGroup {
    /// First shard of the run.
    first_shard: usize,
    /// The learners, between their visits to the shards; an env's
    /// [`EnvState::learner`] indexes this list.
    slots: Vec<LearnerSlot>,
    /// Each slot's learner index in the plan.
    global: Vec<u32>,
}

/// Groups the shards of `of_env` (learner index of every env, `k` envs per shard) into
/// runs of consecutive shards that share no learner with any other run: (first shard of
/// each run, the run of each learner).
fn learner_runs(of_env: &[u32], learners: usize, k: usize) -> (Vec<usize>, Vec<usize>) {
    let mut span = vec![(usize::MAX, 0usize); learners];
    for (e, &l) in of_env.iter().enumerate() {
        let s = &mut span[l as usize];
        *s = (s.0.min(e / k), s.1.max(e / k));
    }
    // Merge the learners' shard intervals: a run ends where no learner spans on.
    let shards = of_env.len().div_ceil(k);
    let mut reach = vec![0usize; shards];
    for &(lo, hi) in span.iter().filter(|s| s.0 != usize::MAX) {
        reach[lo] = reach[lo].max(hi);
    }
    let mut firsts = Vec::new();
    let mut run_of_shard = vec![0usize; shards];
    let mut end = 0;
    for (sh, &r) in reach.iter().enumerate() {
        if sh > end || sh == 0 {
            firsts.push(sh);
        }
        end = end.max(r).max(sh);
        run_of_shard[sh] = firsts.len() - 1;
    }
    let run_of_learner = span
        .iter()
        .map(|&(lo, _)| {
            if lo == usize::MAX {
                0
            } else {
                run_of_shard[lo]
            }
        })
        .collect();
    (firsts, run_of_learner)
}

/// The worker threads a `threads` setting means: itself, or for 0 the default of a rayon
/// pool (`RAYON_NUM_THREADS` if set, else every core).
pub fn resolve_threads(threads: usize) -> usize {
    if threads > 0 {
        threads
    } else {
        rayon::current_num_threads()
    }
}

/// The per-env random stream: ChaCha8 seeded with `seed`, stream = env index.
pub fn env_rng(seed: u64, env: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(env);
    r
}

impl Engine {
    /// Builds the world: shards of K envs at their first start, nothing stepped yet.
    pub fn new(scenario: &Scenario, mut cfg: EngineConfig) -> anyhow::Result<Engine> {
        let envs = cfg.plan.first.len();
        anyhow::ensure!(envs > 0, "no environments to run");
        anyhow::ensure!(!cfg.plan.starts.is_empty(), "no start states");
        anyhow::ensure!(
            cfg.plan.episodes_of_env.is_empty() || cfg.plan.episodes_of_env.len() == envs,
            "episode counts for {} of {envs} envs",
            cfg.plan.episodes_of_env.len()
        );
        anyhow::ensure!(
            cfg.plan.streams.is_empty() || cfg.plan.streams.len() == envs,
            "{} random streams for {envs} envs",
            cfg.plan.streams.len()
        );
        anyhow::ensure!(
            cfg.envs_per_world > 0,
            "--envs-per-world must be at least 1"
        );
        let k = cfg.envs_per_world.min(envs);
        let learners = std::mem::take(&mut cfg.learners);
        match (&learners, cfg.policy) {
            (LearnerPlan::None, PolicyKind::Learner { .. }) => {
                anyhow::bail!("a learner policy needs learners")
            }
            (
                LearnerPlan::Owned(_)
                | LearnerPlan::PerShard(_)
                | LearnerPlan::Shared { .. }
                | LearnerPlan::Frozen { .. },
                p,
            ) if !matches!(p, PolicyKind::Learner { .. }) => {
                anyhow::bail!("learners given with the {p:?} policy: use PolicyKind::Learner")
            }
            (LearnerPlan::Owned(l), _) => anyhow::ensure!(
                l.len() == envs,
                "{} owned learners for {envs} envs",
                l.len()
            ),
            (LearnerPlan::PerShard(l), _) => anyhow::ensure!(
                l.len() == envs.div_ceil(k),
                "{} per-shard learners for {} shards",
                l.len(),
                envs.div_ceil(k)
            ),
            (LearnerPlan::Frozen { learners, of_env }, _) => anyhow::ensure!(
                of_env.len() == envs && of_env.iter().all(|&i| (i as usize) < learners.len()),
                "frozen learner plan does not cover the {envs} envs"
            ),
            (LearnerPlan::Shared { learners, of_env }, _) => anyhow::ensure!(
                of_env.len() == envs
                    && of_env.iter().all(|&i| (i as usize) < learners.len())
                    && learners.len() <= usize::from(u16::MAX),
                "shared learner plan does not cover the {envs} envs"
            ),
            _ => {}
        }
        if let PolicyKind::Learner { train: true } = cfg.policy {
            anyhow::ensure!(
                matches!(
                    learners,
                    LearnerPlan::Owned(_) | LearnerPlan::PerShard(_) | LearnerPlan::Shared { .. }
                ),
                "training needs owned, per-shard or shared learners"
            );
        }
        // Per env: its learner, moved (owned) or shared (frozen).
        let mut per_shard: Vec<Option<Sarsa>> = Vec::new();
        let mut shared: Vec<LearnerGroup> = Vec::new();
        // Per env: its group and its learner's index in the group.
        let mut shared_of_env: Vec<(usize, u16)> = Vec::new();
        let mut per_env: Vec<Option<LearnerRef>> = match learners {
            LearnerPlan::None => (0..envs).map(|_| None).collect(),
            LearnerPlan::Shared { learners, of_env } => {
                let (firsts, run_of) = learner_runs(&of_env, learners.len(), k);
                shared = firsts
                    .iter()
                    .map(|&first_shard| LearnerGroup {
                        first_shard,
                        slots: Vec::new(),
                        global: Vec::new(),
                    })
                    .collect();
                let mut local = Vec::with_capacity(learners.len());
                for (i, l) in learners.into_iter().enumerate() {
                    let g = &mut shared[run_of[i]];
                    local.push(g.slots.len() as u16);
                    g.global.push(i as u32);
                    g.slots.push(LearnerSlot {
                        phi: l.new_phi(),
                        phi_next: l.new_phi(),
                        learner: LearnerRef::Owned(l),
                    });
                }
                shared_of_env = of_env
                    .iter()
                    .map(|&l| (run_of[l as usize], local[l as usize]))
                    .collect();
                (0..envs).map(|_| None).collect()
            }
            LearnerPlan::PerShard(v) => {
                per_shard = v.into_iter().map(Some).collect();
                (0..envs).map(|_| None).collect()
            }
            LearnerPlan::Owned(v) => v.into_iter().map(|l| Some(LearnerRef::Owned(l))).collect(),
            LearnerPlan::Frozen { learners, of_env } => of_env
                .iter()
                .map(|&i| Some(LearnerRef::Frozen(Arc::clone(&learners[i as usize]))))
                .collect(),
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.threads)
            .build()?;
        let n_links = scenario.robot.links.len();
        let parts = crate::scenario::object_parts(&scenario.object.shape)
            .map_err(|FieldError { field, reason }| anyhow::anyhow!("{field}: {reason}"))?
            .len();
        let sim = SimConfig {
            scenario: Arc::new(scenario.clone()),
            k,
            layout: Layout::for_envs_per_world(k),
            envs,
            links_per_env: 2 * n_links,
            contact_slots: ((2 * n_links + 1) * parts * 2)
                .min(crate::grasp::closure::MAX_CLOSURE_CONTACTS),
            state_dim: scenario.state_dim(),
            reach: scenario.reach(),
            object: object_props(scenario),
            part_centres: crate::scenario::part_centres(scenario),
            gamma: scenario.learner.gamma,
            policy: cfg.policy,
            batch: cfg.policy == PolicyKind::External,
            judge: scenario.hold.enabled,
            squeeze_steps: crate::scenario::hold_steps(
                scenario.hold.squeeze_time,
                scenario.physics.dt,
            ),
            run_steps: crate::scenario::hold_steps(scenario.hold.duration, scenario.physics.dt),
        };
        let step = StepParams::new(scenario, &sim.object);
        let first_phase = if sim.batch {
            Phase::Waiting
        } else {
            Phase::Decide
        };
        let n_shards = envs.div_ceil(k);
        let mut shards = Vec::with_capacity(n_shards);
        for sh in 0..n_shards {
            let first = sh * k;
            let count = k.min(envs - first);
            // Each env's stream, and the first episode's draws from it (none without
            // noise): the start pose and physics, then the first state's noise.
            let mut rngs: Vec<Option<EnvRng>> = (first..first + count)
                .map(|e| {
                    Some(EnvRng(match cfg.plan.streams.get(e) {
                        Some(&(seed, stream)) => env_rng(seed, stream),
                        None => env_rng(cfg.seed, e as u64),
                    }))
                })
                .collect();
            let mut draws = Vec::with_capacity(count);
            let mut first_obs = Vec::with_capacity(count);
            for (e, rng) in (first..first + count).zip(rngs.iter_mut()) {
                let rng = &mut rng.as_mut().expect("fresh").0;
                let (start, physics) = draw_episode(scenario, rng, cfg.plan.start(e, 0));
                let mut obs = start_state(scenario, start);
                perturb_state(scenario, rng, &mut obs);
                draws.push((start, physics));
                first_obs.push(obs);
            }
            let starts: Vec<[f32; 3]> = draws.iter().map(|d| d.0).collect();
            let mut phys = ShardPhysics::build(scenario, count, &starts, sim.layout);
            if scenario.noise.draws_physics() {
                for (slot, (_, physics)) in draws.iter().enumerate() {
                    phys.apply_episode_physics(scenario, slot, physics);
                }
            }
            let mut world = World::new();
            let mut env_entities = Vec::with_capacity(count);
            let mut slots = Vec::new();
            if let Some(l) = per_shard.get_mut(sh).and_then(Option::take) {
                slots.push(LearnerSlot {
                    phi: l.new_phi(),
                    phi_next: l.new_phi(),
                    learner: LearnerRef::Owned(l),
                });
            }
            for (slot, e) in (first..first + count).enumerate() {
                let start = starts[slot];
                let (learner, traces) = match per_env[e].take() {
                    None if !shared.is_empty() => {
                        let (g, i) = shared_of_env[e];
                        let traces = shared[g].slots[i as usize].learner.get().new_traces();
                        (Some(i), Some(traces))
                    }
                    Some(l) => {
                        let traces = l.get().new_traces();
                        slots.push(LearnerSlot {
                            phi: l.get().new_phi(),
                            phi_next: l.get().new_phi(),
                            learner: l,
                        });
                        (Some((slots.len() - 1) as u16), Some(traces))
                    }
                    None if !slots.is_empty() => {
                        (Some(0), Some(slots[0].learner.get().new_traces()))
                    }
                    None => (None, None),
                };
                let state = EnvState {
                    index: e as u32,
                    phase: first_phase,
                    offset: phys.envs[slot].offset,
                    action: 0,
                    next_action: None,
                    steps_in_action: 0,
                    actions_taken: 0,
                    ret: 0.0,
                    discount: 1.0,
                    reward: 0.0,
                    arms_touched: false,
                    non_finite: false,
                    contact_count: 0,
                    touchers: 0,
                    closure: false,
                    closures: 0,
                    env_steps: 0,
                    episodes_done: 0,
                    start,
                    start_cursor: 1,
                    episodes_left: cfg
                        .plan
                        .episodes(e)
                        .map_or(u32::MAX, |n| n.saturating_sub(1)),
                    obs: first_obs[slot],
                    prev_obs: first_obs[slot],
                    learner,
                };
                let rng = rngs[slot].take().expect("one stream per env");
                let id = world
                    .spawn((state, rng, Eligibility(traces), GraspCheck::default()))
                    .id();
                env_entities.push(id);
            }
            let physics: Vec<EpisodePhysics> = draws.iter().map(|d| d.1).collect();
            spawn_members(&mut world, &sim, &phys, &env_entities, &physics);
            // Reserve every record a bounded plan will produce, so the reset stage never
            // grows the log; unbounded runs are drained by their driver.
            let log_capacity = match (cfg.record_episodes, cfg.plan.episodes_per_env) {
                (false, _) => 0,
                _ if !cfg.plan.episodes_of_env.is_empty() => cfg.plan.episodes_of_env
                    [first..first + count]
                    .iter()
                    .map(|&n| n as usize)
                    .sum(),
                (true, Some(e)) => count * e as usize,
                (true, None) => count.max(64),
            };
            world.insert_resource(phys);
            world.insert_resource(sim.clone());
            world.insert_resource(step);
            world.insert_resource(Starts(cfg.plan.clone()));
            world.insert_resource(ActionBuffer(vec![0; count]));
            world.insert_resource(BatchCommand::None);
            world.insert_resource(EpisodeLog {
                enabled: cfg.record_episodes,
                records: Vec::with_capacity(log_capacity),
                grasps: Vec::with_capacity(log_capacity),
            });
            world.insert_resource(RunStats::default());
            world.insert_resource(StageTimes::default());
            world.insert_resource(StageClock::default());
            world.insert_resource(Live(count));
            world.insert_resource(LearnSegment::ALL);
            world.insert_resource(Learners(slots));
            world.insert_resource(ShardInfo {
                index: sh as u32,
                first_env: first as u32,
                len: count as u32,
            });
            let (mut schedule, mut learn) = if shared.is_empty() {
                (build_schedule(), None)
            } else {
                (build_collect_schedule(), Some(build_learn_schedule()))
            };
            for s in std::iter::once(&mut schedule).chain(learn.as_mut()) {
                if let Err(e) = s.initialize(&mut world) {
                    anyhow::bail!("schedule: {}", e.to_string(s.graph(), &world));
                }
            }
            shards.push(ShardWorld {
                world,
                schedule,
                learn,
            });
        }
        let mut engine = Engine {
            shards,
            sim,
            step,
            pool,
            shared,
        };
        // Shared learners choose every env's first action before the first tick (the
        // learn part of a tick does it for the episodes that start later).
        learn_groups(&mut engine.shards, &mut engine.shared);
        Ok(engine)
    }

    /// Runs one tick in every shard.
    pub fn tick(&mut self) {
        self.run_ticks(1);
    }

    /// Runs `n` ticks in every shard: shards in parallel, each shard's ticks in a row
    /// while its data is hot.
    pub fn run_ticks(&mut self, n: u64) {
        run_ticks_in(&self.pool, &mut self.shards, &mut self.shared, n);
    }

    /// [`Engine::run_ticks`] on `pool` instead of the engine's own (a benchmark's
    /// one-thread baseline); the results are the same on any pool.
    pub fn run_ticks_on(&mut self, pool: &rayon::ThreadPool, n: u64) {
        run_ticks_in(pool, &mut self.shards, &mut self.shared, n);
    }

    /// Runs every shard on its own, `first(shard index)` ticks and then one at a time until
    /// `done(shard index, its world)` holds: shards in parallel, each visited once for all
    /// its ticks while its data is hot, none ticked further than it needs. With no
    /// shared learner shards are independent, so this gives every shard the state that
    /// ticking all of them in lockstep until `done` holds for every one gives (a shard's
    /// tick changes nothing once `done` holds for it, as the batch API's waiting envs),
    /// and every shard's tick count is then set to the longest shard's, as lockstep
    /// would have counted. With shared learners, whose updates must come in env order
    /// tick by tick, it ticks in lockstep.
    pub fn run_each_until(
        &mut self,
        first: impl Fn(usize) -> u64 + Sync,
        done: impl Fn(usize, &World) -> bool + Sync,
    ) {
        use rayon::prelude::*;
        if !self.shared.is_empty() {
            let most = (0..self.shards.len()).map(&first).max().unwrap_or(0);
            self.run_ticks(most);
            while !self
                .shards
                .iter()
                .enumerate()
                .all(|(i, s)| done(i, &s.world))
            {
                self.run_ticks(1);
            }
            return;
        }
        self.pool.install(|| {
            self.shards.par_iter_mut().enumerate().for_each(|(i, s)| {
                s.run(first(i));
                while !done(i, &s.world) && s.world.resource::<Live>().0 > 0 {
                    s.run(1);
                }
            })
        });
        let ticks = self.stats().ticks;
        for s in &mut self.shards {
            s.world.resource_mut::<RunStats>().ticks = ticks;
        }
    }

    /// Ticks until every env is idle, `every` ticks per shard visit; `progress` is
    /// called after each visit.
    pub fn run_until_idle(&mut self, every: u64, mut progress: impl FnMut(&Engine)) {
        while self.live() > 0 {
            self.run_ticks(every.max(1));
            progress(self);
        }
    }

    /// Envs not idle.
    pub fn live(&self) -> usize {
        self.shards
            .iter()
            .map(|s| s.world.resource::<Live>().0)
            .sum()
    }

    /// Run counters, summed over shards.
    pub fn stats(&self) -> RunStats {
        let mut t = RunStats::default();
        for s in &self.shards {
            let r = s.world.resource::<RunStats>();
            t.ticks = t.ticks.max(r.ticks);
            t.env_steps += r.env_steps;
            t.decisions += r.decisions;
            t.episodes += r.episodes;
            t.goal += r.goal;
            t.too_far += r.too_far;
            t.arms_touch += r.arms_touch;
            t.timeout += r.timeout;
            t.non_finite += r.non_finite;
            t.tunnelled += r.tunnelled;
        }
        t
    }

    /// Per-stage wall time, summed over shards (thread time, not wall time).
    pub fn stage_times(&self) -> StageTimes {
        let mut t = StageTimes::default();
        for s in &self.shards {
            for (a, b) in t.0.iter_mut().zip(s.world.resource::<StageTimes>().0) {
                *a += b;
            }
        }
        t
    }

    /// The configuration derived from the scenario.
    pub fn config(&self) -> &SimConfig {
        &self.sim
    }

    /// The step parameters every shard runs with.
    pub fn step_params(&self) -> &StepParams {
        &self.step
    }

    /// Whether goals are judged — squeezed and hold-tested in the episode, before they
    /// are scored ([`crate::sim::hold`]) — on by default when the scenario's `hold.enabled`.
    /// Training passes turn it off unless the reward depends on the verdict
    /// (`rewards.dropped`), and the learning curve's evaluations turn it off: their
    /// episodes are not reported one by one. It stays on whenever the scenario's
    /// episodes depend on the verdict ([`Scenario::judges`]). Set it before the first
    /// tick. The grasp quality ε is always computed.
    pub fn set_hold_test(&mut self, on: bool) {
        // With `hold.goal: Held` the episode itself depends on the verdict.
        let on = on || self.sim.scenario.judges(false);
        self.sim.judge = on;
        for s in &mut self.shards {
            s.world.resource_mut::<SimConfig>().judge = on;
        }
    }

    /// Whether goals are judged ([`Engine::set_hold_test`]).
    pub fn hold_test(&self) -> bool {
        self.sim.judge
    }

    /// Takes the finished episodes recorded so far, in (env, episode) order. Goal
    /// records get their grasp quality ε, one grasp per task on the engine's pool (their
    /// hold test, when goals are judged, ran in the episode); nothing else of a record
    /// depends on it.
    pub fn drain_episodes(&mut self) -> Vec<EpisodeRecord> {
        use rayon::prelude::*;
        let mut out = Vec::new();
        let mut grasps = Vec::new();
        for s in &mut self.shards {
            let mut log = s.world.resource_mut::<EpisodeLog>();
            let first = out.len();
            grasps.extend(log.grasps.drain(..).map(|g| (first + g.record as usize, g)));
            out.append(&mut log.records);
        }
        if !grasps.is_empty() {
            let (sc, object) = (&self.sim.scenario, &self.sim.object);
            let eps: Vec<f32> = self.pool.install(|| {
                grasps
                    .par_iter()
                    .map(|(_, g)| g.epsilon(sc, object))
                    .collect()
            });
            for ((i, _), eps) in grasps.iter().zip(eps) {
                out[*i].epsilon = Some(eps);
            }
        }
        out.sort_by_key(|r| (r.env, r.episode));
        out
    }

    /// Takes the owned (or per-shard) learners back, in env (shard) order; empty without.
    pub fn take_learners(&mut self) -> Vec<Sarsa> {
        let groups = std::mem::take(&mut self.shared);
        let mut shared: Vec<Option<Sarsa>> = Vec::new();
        for g in groups {
            for (slot, i) in g.slots.into_iter().zip(g.global) {
                let i = i as usize;
                if shared.len() <= i {
                    shared.resize_with(i + 1, || None);
                }
                if let LearnerRef::Owned(l) = slot.learner {
                    shared[i] = Some(l);
                }
            }
        }
        let mut out: Vec<Sarsa> = shared.into_iter().flatten().collect();
        for s in &mut self.shards {
            let slots = std::mem::take(&mut s.world.resource_mut::<Learners>().0);
            out.extend(slots.into_iter().filter_map(|slot| match slot.learner {
                LearnerRef::Owned(l) => Some(l),
                LearnerRef::Frozen(_) => None,
            }));
        }
        out
    }

    /// Runs `f` inside the engine's thread pool.
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        self.pool.install(f)
    }
}

/// The [`Link`]s of one env with handles `h` at its zero pose, right arm first (which of
/// them the policy drives is its [`Arm`](crate::sim::components::Arm)s' to say).
pub fn env_links<'a>(
    sc: &'a Scenario,
    h: &'a crate::sim::shard::EnvHandles,
) -> impl Iterator<Item = Link> + 'a {
    let n = sc.robot.links.len();
    h.links
        .iter()
        .enumerate()
        .map(move |(k, &(body, collider, joint))| {
            let side = if k < n { Side::Right } else { Side::Left };
            let spec = &sc.robot.links[k % n];
            Link {
                side,
                index: (k % n) as u8,
                body,
                collider,
                joint,
                half_length: 0.5 * spec.length,
                radius: spec.radius,
                limits: spec.limits,
                kp: spec.kp,
                kd: spec.kd,
                angle: 0.0,
                velocity: 0.0,
                target: 0.0,
                target_dirty: false,
            }
        })
}

/// Spawns the links, arms, object and contact slots of every env, kind by kind, in env order
/// (so that each kind's table is in env order).
fn spawn_members(
    world: &mut World,
    sim: &SimConfig,
    phys: &ShardPhysics,
    envs: &[Entity],
    physics: &[EpisodePhysics],
) {
    let sc = &sim.scenario;
    for h in &phys.envs {
        for link in env_links(sc, h) {
            world.spawn(link);
        }
    }
    let arms = Arm::pair(sc);
    for _ in &phys.envs {
        for arm in arms {
            world.spawn(arm);
        }
    }
    for ((h, &env), physics) in phys.envs.iter().zip(envs).zip(physics) {
        let start = world
            .get::<EnvState>(env)
            .map(|s| s.start)
            .unwrap_or_default();
        world.spawn(Object {
            body: h.object,
            pose: start,
            com: glam::Vec2::new(start[0], start[1]),
            speed: 0.0,
            physics: *physics,
            table: TableFriction::new(physics.mu_table, &sc.physics, &sim.object),
        });
    }
    for _ in envs {
        for _ in 0..sim.contact_slots {
            world.spawn(Contact::default());
        }
    }
}

/// The learn part of a tick ([`ShardWorld::learn_with`]) in every shard of `shards`,
/// which begin with `groups[0]`'s first shard: the groups in parallel, the shards of a
/// group one after another in order.
fn learn_groups(shards: &mut [ShardWorld], groups: &mut [LearnerGroup]) {
    match groups {
        [] => {}
        [g] => {
            for s in shards.iter_mut() {
                s.learn_with(&mut g.slots);
            }
        }
        _ => {
            let (a, b) = groups.split_at_mut(groups.len() / 2);
            let (sa, sb) = shards.split_at_mut(b[0].first_shard - a[0].first_shard);
            rayon::join(|| learn_groups(sa, a), || learn_groups(sb, b));
        }
    }
}

/// `n` ticks of `shards` on `pool` ([`Engine::run_ticks`]); `shared` holds the shared
/// learners between their visits to the shards (empty: every learner lives in its shard).
fn run_ticks_in(
    pool: &rayon::ThreadPool,
    shards: &mut [ShardWorld],
    shared: &mut [LearnerGroup],
    n: u64,
) {
    use rayon::prelude::*;
    if shared.is_empty() {
        pool.install(|| shards.par_iter_mut().for_each(|s| s.run(n)));
        return;
    }
    // Shared learners: every tick, the shards collect in parallel, then learn one
    // after another in env order. The whole loop runs inside the pool, so the
    // serial part runs on a worker and the others stay awake for the next tick
    // (a pool entered from outside once per tick costs a thread wake-up each).
    pool.install(|| {
        for _ in 0..n {
            if shards.iter().all(|s| s.world.resource::<Live>().0 == 0) {
                return;
            }
            shards.par_iter_mut().for_each(|s| s.run(1));
            learn_groups(shards, shared);
        }
    });
}

#[cfg(test)]
mod tests {
    use std::time::Instant;

    use super::*;
    use crate::sim::systems::Stage;

    #[test]
    fn shards_group_into_runs_that_share_no_learner() {
        // Two learners, four envs each, two envs per shard: two runs of two shards.
        let of_env = [0, 0, 0, 0, 1, 1, 1, 1];
        assert_eq!(learner_runs(&of_env, 2, 2), (vec![0, 2], vec![0, 1]));
        // Learner 1's envs straddle shards 1 and 2: they join one run.
        let of_env = [0, 0, 1, 1, 1, 2, 3, 3];
        assert_eq!(
            learner_runs(&of_env, 4, 2),
            (vec![0, 1, 3], vec![0, 1, 1, 2])
        );
        // Interleaved learners: one run.
        assert_eq!(learner_runs(&[0, 1, 0, 1], 2, 1), (vec![0], vec![0, 0]));
        // A learner spanning shards 0–3 swallows the runs inside it.
        let of_env = [0, 1, 2, 0];
        assert_eq!(learner_runs(&of_env, 3, 1), (vec![0], vec![0, 0, 0]));
        // A learner without envs belongs to the first run.
        assert_eq!(learner_runs(&[1, 2], 3, 1), (vec![0, 1], vec![0, 0, 1]));
    }

    #[test]
    fn every_stage_is_timed_and_the_laps_cover_the_tick() {
        let sc = Scenario::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/single_arm_small_box.ron"
        ))
        .unwrap();
        let starts = sc.test_region.starts(0.0);
        let mut e = Engine::new(
            &sc,
            EngineConfig {
                envs_per_world: 4,
                seed: 0,
                threads: 1,
                policy: PolicyKind::Random,
                plan: StartPlan::cycle(starts, 8),
                record_episodes: false,
                learners: LearnerPlan::None,
            },
        )
        .unwrap();
        let t0 = Instant::now();
        for s in &mut e.shards {
            s.run(300);
        }
        let wall = t0.elapsed();
        let times = e.stage_times();
        for st in Stage::ALL {
            assert!(!times.0[st as usize].is_zero(), "{st:?} never timed");
        }
        // The laps partition each tick: they sum to no more than the wall time, and to
        // most of it (the rest is the loop around the schedule).
        let sum: std::time::Duration = times.0.iter().sum();
        assert!(
            sum <= wall,
            "stage times {sum:?} exceed the wall time {wall:?}"
        );
        assert!(2 * sum >= wall, "stage times {sum:?} of {wall:?}");
    }
}
