//! Throughput benchmark: the whole tick pipeline against a bare rapier loop over the
//! same packing, measured in one process.
//!
//! [`run_bench`] builds two things from one scenario and one start plan
//! ([`StartPlan::cycle`] over the test points):
//!
//! * **pipeline**: an [`Engine`] (all 11 stages, `policy` choosing actions — Random by
//!   default; the learner's SARSA updates run when `policy` is
//!   `PolicyKind::Learner { train: true }`), driven by `run_ticks(chunk)` as `wholearm run`
//!   drives it;
//! * **bare**: the same rapier worlds ([`ShardPhysics::build`] with the same K envs per
//!   world, bodies, joints, motors, dt and solver settings), stepped without ECS, contact
//!   reading, closure test or learning. Per env: a seeded random action (target =
//!   measured angle plus its Δ, clamped, sent with `set_motor_position`) whenever every
//!   active joint is within the joint tolerance of its target or the step cap ran out;
//!   the same top-down table friction; a [`ShardPhysics::reset_env`] after `action_cap`
//!   actions. Shards run in parallel (rayon), each `chunk` steps in a row, as the engine
//!   runs them.
//!
//! Both are warmed up (`warmup_ticks`), then measured in `rounds` interleaved rounds —
//! pipeline at `threads`, bare at `threads`, pipeline at 1 thread, bare at 1 thread —
//! so that machine noise (other builds on the same cores) hits all four alike and the
//! ratios stay meaningful even when the absolute figures drift. Each measurement totals
//! `seconds` of wall time. Reported: env physics steps, decisions and episodes per
//! second; ratio = pipeline / bare env steps/s; scaling = pipeline at `threads` / at 1
//! thread; resident memory per env (RSS growth from before building to after warm-up,
//! divided by envs); and the share of each stage in the pipeline's summed thread time.

use std::time::{Duration, Instant};

use anyhow::Context;
use glam::Vec2;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::{ImpulseJointHandle, RigidBodyHandle, Vector};
use rayon::prelude::*;
use serde::Serialize;

use wholearm::components::Side;
use wholearm::engine::{
    env_rng, Engine, EngineConfig, LearnerPlan, PolicyKind, RunStats, StartPlan,
};
use wholearm::eval::test_starts;
use wholearm::scenario::{ActiveArms, Scenario};
use wholearm::shard::{env_offset, object_props, ShardPhysics};
use wholearm::systems::{Stage, STAGE_COUNT};

/// What to benchmark and for how long.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// The scenario (see [`BenchConfig::load`] to read one from a file).
    pub scenario: Scenario,
    /// Number of environments. Default 4096.
    pub envs: usize,
    /// Environments per rapier world, K. Default 64.
    pub envs_per_world: usize,
    /// Threads of the measured runs (the scaling baseline is always 1). Default 2; 0 means
    /// all cores.
    pub threads: usize,
    /// Wall time of each of the four measurements, s. Default 4.
    pub seconds: f64,
    /// Who chooses the pipeline's actions. Default `PolicyKind::Learner { train: true }`:
    /// tile-coded SARSA(λ) with ε = 1 (uniformly random actions, as in the bare loop) and
    /// an update at every decision; [`PolicyKind::Random`] leaves the learner out.
    pub policy: PolicyKind,
    /// Seed of every random stream (pipeline and bare loop). Default 0.
    pub seed: u64,
    /// Ticks (physics steps) run before measuring. Default 300.
    pub warmup_ticks: u64,
    /// Ticks each shard runs per visit (`run_ticks(chunk)`). Default 32.
    pub chunk: u64,
    /// Interleaved measurement rounds. Default 4.
    pub rounds: usize,
}

impl BenchConfig {
    /// The defaults for `scenario`: 4096 envs, K = 64, 2 threads, 4 s per measurement.
    pub fn new(scenario: Scenario) -> BenchConfig {
        BenchConfig {
            scenario,
            envs: 4096,
            envs_per_world: 64,
            threads: 2,
            seconds: 4.0,
            policy: PolicyKind::Learner { train: true },
            seed: 0,
            warmup_ticks: 300,
            chunk: 32,
            rounds: 4,
        }
    }

    /// The defaults for the scenario file at `path`.
    pub fn load(path: impl AsRef<std::path::Path>) -> anyhow::Result<BenchConfig> {
        let path = path.as_ref();
        let sc = Scenario::load(path).with_context(|| format!("loading {}", path.display()))?;
        Ok(BenchConfig::new(sc))
    }
}

/// Counts and rates of one measurement.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Throughput {
    /// Wall time measured, s.
    pub seconds: f64,
    /// Env physics steps (one env advanced by one rapier step).
    pub env_steps: u64,
    /// Decisions (actions completed).
    pub decisions: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Env physics steps per second.
    pub env_steps_per_s: f64,
    /// Decisions per second.
    pub decisions_per_s: f64,
    /// Episodes per second.
    pub episodes_per_s: f64,
    /// CPU time of the whole process meanwhile, s (user + system, all threads).
    pub cpu_seconds: f64,
    /// Cores the process actually got: `cpu_seconds / seconds`. Below the thread count
    /// when other work shares the machine (or threads idle).
    pub cores_used: f64,
    /// Env physics steps per CPU-second: insensitive to time lost to other processes.
    pub env_steps_per_cpu_s: f64,
}

impl Throughput {
    fn add(&mut self, secs: f64, cpu: f64, steps: u64, decisions: u64, episodes: u64) {
        self.seconds += secs;
        self.cpu_seconds += cpu;
        self.env_steps += steps;
        self.decisions += decisions;
        self.episodes += episodes;
        let s = self.seconds.max(1e-12);
        self.env_steps_per_s = self.env_steps as f64 / s;
        self.decisions_per_s = self.decisions as f64 / s;
        self.episodes_per_s = self.episodes as f64 / s;
        self.cores_used = self.cpu_seconds / s;
        self.env_steps_per_cpu_s = self.env_steps as f64 / self.cpu_seconds.max(1e-12);
    }
}

/// One stage's part of the pipeline's thread time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageShare {
    /// Stage name ([`Stage::name`]).
    pub stage: &'static str,
    /// Share of the summed stage time, %.
    pub percent: f64,
    /// Thread time per env physics step, µs.
    pub us_per_env_step: f64,
}

/// Everything [`run_bench`] measured.
#[derive(Debug, Clone)]
pub struct BenchReport {
    /// Scenario name.
    pub scenario: String,
    /// Number of envs.
    pub envs: usize,
    /// Envs per rapier world (after clamping to `envs`).
    pub k: usize,
    /// Threads of the measured runs.
    pub threads: usize,
    /// The pipeline's policy.
    pub policy: String,
    /// CPU model and logical CPU count, from /proc/cpuinfo.
    pub cpu: String,
    /// `git rev-parse --short HEAD` (+ "-dirty" with uncommitted changes), or "unknown".
    pub commit: String,
    /// Pipeline at `threads`.
    pub pipeline: Throughput,
    /// Pipeline at 1 thread.
    pub pipeline_1thread: Throughput,
    /// Bare rapier loop at `threads`.
    pub bare: Throughput,
    /// Bare rapier loop at 1 thread.
    pub bare_1thread: Throughput,
    /// Pipeline env steps/s over bare env steps/s, both at `threads`.
    pub ratio: f64,
    /// The same ratio per CPU-second (env steps per CPU-second of the process), at
    /// `threads`: insensitive to time lost to other processes.
    pub ratio_cpu: f64,
    /// Pipeline over bare env steps/s, both at 1 thread.
    pub ratio_1thread: f64,
    /// Pipeline env steps/s at `threads` over at 1 thread.
    pub scaling: f64,
    /// The bare loop's scaling.
    pub bare_scaling: f64,
    /// Scaling from CPU time rather than wall time: `threads` × (pipeline env steps per
    /// CPU-second at `threads`) / (at 1 thread). Equals `scaling` on an idle machine; on a
    /// shared one it is what `scaling` would be if every thread had a core to itself
    /// (it still counts threads idling or spinning inside the run).
    pub scaling_cpu: f64,
    /// The same for the bare loop.
    pub bare_scaling_cpu: f64,
    /// Load averages (1, 5, 15 min) when the run started and when it ended.
    pub load_average: [[f64; 3]; 2],
    /// The pipeline's resident memory per env, bytes (RSS growth over build and warm-up).
    pub memory_per_env_bytes: f64,
    /// The bare loop's resident memory per env, bytes.
    pub bare_memory_per_env_bytes: f64,
    /// Stage shares of the pipeline at `threads`, in run order.
    pub stages: Vec<StageShare>,
    /// Summed stage time over (wall time × threads) of the pipeline at `threads`: the rest
    /// is scheduling, rayon and idle time.
    pub stage_coverage: f64,
}

impl BenchReport {
    /// A human-readable table.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let t = self.threads;
        let _ = writeln!(s, "wholearm bench: {}", self.scenario);
        let _ = writeln!(
            s,
            "  envs {}, K = {}, threads {}, policy {}, {:.1} s per measurement",
            self.envs, self.k, t, self.policy, self.pipeline.seconds
        );
        let _ = writeln!(s, "  cpu {}", self.cpu);
        let _ = writeln!(s, "  commit {}", self.commit);
        let [a, b] = self.load_average;
        let _ = writeln!(
            s,
            "  load average {:.2} {:.2} {:.2} at start, {:.2} {:.2} {:.2} at end",
            a[0], a[1], a[2], b[0], b[1], b[2]
        );
        let _ = writeln!(
            s,
            "  {:<22} {:>13} {:>13} {:>12} {:>7} {:>14}",
            "", "env steps/s", "decisions/s", "episodes/s", "cores", "steps/CPU-s"
        );
        let rows = [
            (format!("pipeline ({t} thr)"), &self.pipeline),
            ("pipeline (1 thr)".to_string(), &self.pipeline_1thread),
            (format!("bare rapier ({t} thr)"), &self.bare),
            ("bare rapier (1 thr)".to_string(), &self.bare_1thread),
        ];
        for (name, r) in rows {
            let _ = writeln!(
                s,
                "  {:<22} {:>13.0} {:>13.0} {:>12.0} {:>7.2} {:>14.0}",
                name,
                r.env_steps_per_s,
                r.decisions_per_s,
                r.episodes_per_s,
                r.cores_used,
                r.env_steps_per_cpu_s
            );
        }
        let _ = writeln!(
            s,
            "  ratio pipeline / bare  {:.3} ({t} thr); per CPU-second {:.3}; at 1 thr {:.3}",
            self.ratio, self.ratio_cpu, self.ratio_1thread
        );
        let _ = writeln!(
            s,
            "  scaling {t} / 1 thr     {:.2} (bare {:.2}); from CPU time {:.2} (bare {:.2})",
            self.scaling, self.bare_scaling, self.scaling_cpu, self.bare_scaling_cpu
        );
        let _ = writeln!(
            s,
            "  memory per env         {:.1} KiB (bare {:.1} KiB)",
            self.memory_per_env_bytes / 1024.0,
            self.bare_memory_per_env_bytes / 1024.0
        );
        let _ = writeln!(
            s,
            "  stage shares (summed thread time, pipeline at {t} thr; stages cover {:.0}% of wall × threads):",
            100.0 * self.stage_coverage
        );
        for st in &self.stages {
            let _ = writeln!(
                s,
                "    {:<18} {:>6.1}%  {:>7.3} µs/env-step",
                st.stage, st.percent, st.us_per_env_step
            );
        }
        s
    }

    /// The report as JSON (keys as the field names).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "scenario": self.scenario,
            "envs": self.envs,
            "k": self.k,
            "threads": self.threads,
            "policy": self.policy,
            "cpu": self.cpu,
            "commit": self.commit,
            "pipeline": self.pipeline,
            "pipeline_1thread": self.pipeline_1thread,
            "bare": self.bare,
            "bare_1thread": self.bare_1thread,
            "ratio": self.ratio,
            "ratio_cpu": self.ratio_cpu,
            "ratio_1thread": self.ratio_1thread,
            "scaling": self.scaling,
            "bare_scaling": self.bare_scaling,
            "scaling_cpu": self.scaling_cpu,
            "bare_scaling_cpu": self.bare_scaling_cpu,
            "load_average": self.load_average,
            "memory_per_env_bytes": self.memory_per_env_bytes,
            "bare_memory_per_env_bytes": self.bare_memory_per_env_bytes,
            "stages": self.stages,
            "stage_coverage": self.stage_coverage,
        })
    }
}

/// The learners of the measured pipeline: with `PolicyKind::Learner`, one tile-coded
/// SARSA(λ) learner per shard (the scenario's learner settings, one tiling of its n,
/// hashed into [`BENCH_HASH_SIZE`] weights per action so memory stays per-shard small,
/// ε = 1 so the actions are uniformly random like the bare loop's), shared by the
/// shard's envs and updated at every decision.
fn bench_learners(sc: &Scenario, policy: PolicyKind, shards: usize) -> anyhow::Result<LearnerPlan> {
    if !matches!(policy, PolicyKind::Learner { .. }) {
        return Ok(LearnerPlan::None);
    }
    let mut spec = sc.learner.clone();
    spec.features = wholearm::learner::FeatureKind::Tiles;
    spec.tilings = 1;
    spec.hash_size = Some(BENCH_HASH_SIZE);
    // Random actions, as in the bare loop, with every SARSA(λ) update still applied.
    spec.epsilon = wholearm::learner::Epsilon::Constant(1.0);
    let l = wholearm::train::new_learner(sc, &spec)?;
    Ok(LearnerPlan::PerShard(vec![l; shards]))
}

/// Weights per action of each benchmark learner.
pub const BENCH_HASH_SIZE: usize = 4096;

/// Runs the benchmark described by `cfg` (see the [module documentation](self)).
pub fn run_bench(cfg: &BenchConfig) -> anyhow::Result<BenchReport> {
    anyhow::ensure!(cfg.envs > 0, "bench needs at least one env");
    anyhow::ensure!(cfg.envs_per_world > 0, "envs per world must be at least 1");
    anyhow::ensure!(
        cfg.seconds.is_finite() && cfg.seconds > 0.0,
        "seconds must be finite and positive"
    );
    anyhow::ensure!(cfg.chunk > 0, "chunk must be at least 1 tick");
    let threads = wholearm::engine::resolve_threads(cfg.threads);
    let rounds = cfg.rounds.max(1);
    let sc = &cfg.scenario;
    let plan = StartPlan::cycle(test_starts(sc, sc.test_region.rotation), cfg.envs);

    // Pipeline: build and warm up, measuring resident memory around both.
    let load_before = load_average();
    let rss0 = resident_bytes_trimmed();
    let mut engine = Engine::new(
        sc,
        EngineConfig {
            envs_per_world: cfg.envs_per_world,
            seed: cfg.seed,
            threads,
            policy: cfg.policy,
            plan: plan.clone(),
            record_episodes: false,
            learners: bench_learners(
                sc,
                cfg.policy,
                cfg.envs.div_ceil(cfg.envs_per_world.min(cfg.envs)),
            )?,
        },
    )?;
    engine.run_ticks(cfg.warmup_ticks);
    let rss1 = resident_bytes();
    let k = engine.config().k;

    // Bare loop over the same packing.
    let pool_n = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let pool_1 = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let rss2 = resident_bytes_trimmed();
    let mut bare = BareLoop::new(sc, &plan, k, cfg.seed);
    bare.run(&pool_n, cfg.warmup_ticks);
    let rss3 = resident_bytes();

    let seg = Duration::from_secs_f64(cfg.seconds / rounds as f64);
    let mut pipeline = Throughput::default();
    let mut pipeline_1 = Throughput::default();
    let mut bare_n = Throughput::default();
    let mut bare_1 = Throughput::default();
    let mut stage_time = [Duration::ZERO; STAGE_COUNT];
    let chunk = cfg.chunk;
    for _ in 0..rounds {
        let before = engine.stage_times().0;
        measure_engine(&mut engine, seg, &mut pipeline, |e| e.run_ticks(chunk));
        for (acc, (a, b)) in stage_time
            .iter_mut()
            .zip(engine.stage_times().0.iter().zip(before))
        {
            *acc += a.saturating_sub(b);
        }
        measure_bare(&mut bare, &pool_n, chunk, seg, &mut bare_n);
        measure_engine(&mut engine, seg, &mut pipeline_1, |e| {
            let shards = &mut e.shards;
            pool_1.install(|| shards.par_iter_mut().for_each(|s| s.run(chunk)));
        });
        measure_bare(&mut bare, &pool_1, chunk, seg, &mut bare_1);
    }

    let total: f64 = stage_time.iter().map(Duration::as_secs_f64).sum();
    let steps = pipeline.env_steps.max(1) as f64;
    let stages = Stage::ALL
        .iter()
        .map(|&st| {
            let t = stage_time[st as usize].as_secs_f64();
            StageShare {
                stage: st.name(),
                percent: 100.0 * t / total.max(1e-12),
                us_per_env_step: 1e6 * t / steps,
            }
        })
        .collect();
    let per_env = |a: u64, b: u64| b.saturating_sub(a) as f64 / cfg.envs as f64;
    let ratio_of = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
    Ok(BenchReport {
        scenario: sc.name.clone(),
        envs: cfg.envs,
        k,
        threads,
        policy: format!("{:?}", cfg.policy),
        cpu: cpu_model(),
        commit: git_commit(),
        ratio: ratio_of(pipeline.env_steps_per_s, bare_n.env_steps_per_s),
        ratio_cpu: ratio_of(pipeline.env_steps_per_cpu_s, bare_n.env_steps_per_cpu_s),
        ratio_1thread: ratio_of(pipeline_1.env_steps_per_s, bare_1.env_steps_per_s),
        scaling: ratio_of(pipeline.env_steps_per_s, pipeline_1.env_steps_per_s),
        bare_scaling: ratio_of(bare_n.env_steps_per_s, bare_1.env_steps_per_s),
        scaling_cpu: threads as f64
            * ratio_of(pipeline.env_steps_per_cpu_s, pipeline_1.env_steps_per_cpu_s),
        bare_scaling_cpu: threads as f64
            * ratio_of(bare_n.env_steps_per_cpu_s, bare_1.env_steps_per_cpu_s),
        load_average: [load_before, load_average()],
        pipeline,
        pipeline_1thread: pipeline_1,
        bare: bare_n,
        bare_1thread: bare_1,
        memory_per_env_bytes: per_env(rss0, rss1),
        bare_memory_per_env_bytes: per_env(rss2, rss3),
        stages,
        stage_coverage: total / (pipeline.seconds * threads as f64).max(1e-12),
    })
}

/// Runs `step` on `engine` until `seg` has passed; adds the counts to `acc`.
fn measure_engine(
    engine: &mut Engine,
    seg: Duration,
    acc: &mut Throughput,
    mut step: impl FnMut(&mut Engine),
) {
    let s0: RunStats = engine.stats();
    let c0 = cpu_seconds();
    let t0 = Instant::now();
    loop {
        step(engine);
        if t0.elapsed() >= seg {
            break;
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - c0;
    let s1 = engine.stats();
    acc.add(
        secs,
        cpu,
        s1.env_steps - s0.env_steps,
        s1.decisions - s0.decisions,
        s1.episodes - s0.episodes,
    );
}

/// Runs the bare loop on `pool` in visits of `chunk` steps until `seg` has passed.
fn measure_bare(
    bare: &mut BareLoop,
    pool: &rayon::ThreadPool,
    chunk: u64,
    seg: Duration,
    acc: &mut Throughput,
) {
    let c0 = bare.counts();
    let cpu0 = cpu_seconds();
    let t0 = Instant::now();
    loop {
        bare.run(pool, chunk);
        if t0.elapsed() >= seg {
            break;
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - cpu0;
    let c1 = bare.counts();
    acc.add(secs, cpu, c1[0] - c0[0], c1[1] - c0[1], c1[2] - c0[2]);
}

/// One joint of the bare loop.
#[derive(Debug, Clone, Copy)]
struct BareLink {
    joint: ImpulseJointHandle,
    /// +1 right arm, −1 left (mirrored) arm.
    sign: f32,
    active: bool,
    limits: [f32; 2],
    kp: f32,
    kd: f32,
    angle: f32,
    target: f32,
}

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
struct BareShard {
    phys: ShardPhysics,
    envs: Vec<BareEnv>,
    /// `links_per_env` links per env, env-major.
    links: Vec<BareLink>,
    env_steps: u64,
    decisions: u64,
    episodes: u64,
}

/// Scenario constants the bare loop needs, derived once.
#[derive(Clone)]
struct BareParams {
    sc: Scenario,
    plan: StartPlan,
    links_per_env: usize,
    actions: usize,
    driven: usize,
    delta: f32,
    tol: f32,
    step_cap: u32,
    action_cap: u32,
    /// Table friction: speed and spin lost per step.
    dv: f32,
    dw: f32,
}

/// The bare rapier loop: every shard of the packing, and the constants.
struct BareLoop {
    shards: Vec<BareShard>,
    p: BareParams,
}

impl BareLoop {
    fn new(sc: &Scenario, plan: &StartPlan, k: usize, seed: u64) -> BareLoop {
        let envs = plan.first.len();
        let n = sc.robot.links.len();
        let ph = &sc.physics;
        let o = object_props(sc);
        let p = BareParams {
            sc: sc.clone(),
            plan: plan.clone(),
            links_per_env: 2 * n,
            actions: sc.action_count(),
            driven: sc.driven_joints(),
            delta: sc.control.delta,
            tol: sc.control.joint_tolerance,
            step_cap: sc.control.step_cap,
            action_cap: sc.control.action_cap,
            dv: ph.mu_table * ph.gravity * ph.dt,
            dw: ph.mu_table * o.mass * ph.gravity * o.friction_radius * ph.dt
                / o.inertia.max(1e-12),
        };
        let left_active = sc.robot.active_arms == ActiveArms::Both;
        let shards = (0..envs.div_ceil(k))
            .map(|sh| {
                let first = sh * k;
                let count = k.min(envs - first);
                let starts: Vec<[f32; 3]> =
                    (first..first + count).map(|e| plan.start(e, 0)).collect();
                let phys = ShardPhysics::build(sc, count, &starts);
                let mut links = Vec::with_capacity(count * 2 * n);
                let mut benvs = Vec::with_capacity(count);
                for (slot, h) in phys.envs.iter().enumerate() {
                    for (j, &(_, _, joint)) in h.links.iter().enumerate() {
                        let side = if j < n { Side::Right } else { Side::Left };
                        let spec = &sc.robot.links[j % n];
                        links.push(BareLink {
                            joint,
                            sign: side.sign(),
                            active: side == Side::Right || left_active,
                            limits: spec.limits,
                            kp: spec.kp,
                            kd: spec.kd,
                            angle: 0.0,
                            target: 0.0,
                        });
                    }
                    let e = first + slot;
                    benvs.push(BareEnv {
                        index: e,
                        offset: env_offset(sc, slot),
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
    fn run(&mut self, pool: &rayon::ThreadPool, steps: u64) {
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
    fn counts(&self) -> [u64; 3] {
        self.shards.iter().fold([0; 3], |a, s| {
            [a[0] + s.env_steps, a[1] + s.decisions, a[2] + s.episodes]
        })
    }
}

impl BareShard {
    /// One physics step of the shard: new actions, table friction, step, joint angles,
    /// action ends, episode resets.
    fn step(&mut self, p: &BareParams) {
        let ShardPhysics { bodies, joints, .. } = &mut self.phys;
        let lpe = p.links_per_env;
        let n = lpe / 2;
        // New actions: measured angle + Δ per digit, clamped, to the motors.
        for (env, links) in self.envs.iter_mut().zip(self.links.chunks_mut(lpe)) {
            if !env.need_action {
                continue;
            }
            env.need_action = false;
            env.steps_in_action = 0;
            let a = env.rng.random_range(0..p.actions);
            for (k, l) in links.iter_mut().enumerate() {
                if !l.active {
                    continue;
                }
                let pos = if p.driven > n { k } else { k % n };
                let d = match (a / 3usize.pow((p.driven - 1 - pos) as u32)) % 3 {
                    0 => p.delta,
                    1 => 0.0,
                    _ => -p.delta,
                };
                l.target = (l.angle + d).clamp(l.limits[0], l.limits[1]);
                if let Some(j) = joints.get_mut(l.joint, true) {
                    if let Some(rev) = j.data.as_revolute_mut() {
                        rev.set_motor_position(l.sign * l.target, l.kp, l.kd);
                    }
                }
            }
        }
        // Table friction (as systems/table_friction.rs).
        for env in &self.envs {
            let rb = &mut bodies[env.object];
            let v = rb.linvel();
            let speed = v.length();
            if speed > 0.0 {
                let nv = if speed <= p.dv {
                    Vector::ZERO
                } else {
                    v * (1.0 - p.dv / speed)
                };
                rb.set_linvel(nv, true);
            }
            let w = rb.angvel();
            if w != 0.0 {
                let nw = if w.abs() <= p.dw {
                    0.0
                } else {
                    w - p.dw * w.signum()
                };
                rb.set_angvel(nw, true);
            }
        }
        self.phys.step();
        self.env_steps += self.envs.len() as u64;
        // Joint angles and action ends.
        let phys = &mut self.phys;
        for (slot, (env, links)) in self
            .envs
            .iter_mut()
            .zip(self.links.chunks_mut(lpe))
            .enumerate()
        {
            let mut settled = true;
            for l in links.iter_mut().filter(|l| l.active) {
                if let Some((angle, _)) = phys.joint_angle(l.joint) {
                    l.angle = l.sign * angle;
                }
                settled &= (l.angle - l.target).abs() <= p.tol;
            }
            env.steps_in_action += 1;
            if !(settled || env.steps_in_action >= p.step_cap) {
                continue;
            }
            self.decisions += 1;
            env.actions_taken += 1;
            env.need_action = true;
            if env.actions_taken >= p.action_cap {
                self.episodes += 1;
                env.actions_taken = 0;
                let start = p.plan.start(env.index, env.start_cursor);
                env.start_cursor = env.start_cursor.wrapping_add(1);
                phys.reset_env(&p.sc, slot, env.offset, start);
                for l in links.iter_mut() {
                    l.angle = 0.0;
                    l.target = 0.0;
                }
            }
        }
    }
}

/// Resident set size of this process, bytes (`/proc/self/statm` × page size); 0 if
/// unavailable.
pub fn resident_bytes() -> u64 {
    let pages = std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1)?.parse::<u64>().ok())
        .unwrap_or(0);
    pages * auxv(AT_PAGESZ).unwrap_or(4096)
}

/// The resident set size after handing freed heap memory back to the OS, so that the
/// growth from here measures what is built next, not what an earlier run left free
/// inside the allocator.
fn resident_bytes_trimmed() -> u64 {
    release_free_heap();
    resident_bytes()
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn release_free_heap() {
    extern "C" {
        /// glibc: release free heap memory to the OS (every arena); returns 1 if any.
        fn malloc_trim(pad: usize) -> i32;
    }
    // SAFETY: malloc_trim takes no pointers and is safe to call at any time.
    unsafe {
        malloc_trim(0);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn release_free_heap() {}

/// CPU time (user + system) of this process so far, s; 0 if unavailable.
pub fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    let hz = auxv(AT_CLKTCK).unwrap_or(100).max(1);
    (ticks(11) + ticks(12)) as f64 / hz as f64
}

/// `AT_PAGESZ` of the ELF auxiliary vector.
const AT_PAGESZ: u64 = 6;
/// `AT_CLKTCK` of the ELF auxiliary vector (clock ticks per second of /proc times).
const AT_CLKTCK: u64 = 17;

/// An entry of this process's ELF auxiliary vector (/proc/self/auxv).
fn auxv(key: u64) -> Option<u64> {
    let aux = std::fs::read("/proc/self/auxv").ok()?;
    aux.chunks_exact(16).find_map(|pair| {
        let k = u64::from_ne_bytes(pair[..8].try_into().ok()?);
        let v = u64::from_ne_bytes(pair[8..].try_into().ok()?);
        (k == key && v > 0).then_some(v)
    })
}

/// The 1-, 5- and 15-minute load averages (/proc/loadavg), or zeros.
pub fn load_average() -> [f64; 3] {
    let s = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut v = s.split_whitespace().map(|x| x.parse().unwrap_or(0.0));
    [
        v.next().unwrap_or(0.0),
        v.next().unwrap_or(0.0),
        v.next().unwrap_or(0.0),
    ]
}

/// "model name (N CPUs)" from /proc/cpuinfo, or "unknown".
pub fn cpu_model() -> String {
    let Ok(info) = std::fs::read_to_string("/proc/cpuinfo") else {
        return "unknown".into();
    };
    let model = info
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .map_or("unknown", str::trim);
    let cpus = info.lines().filter(|l| l.starts_with("processor")).count();
    format!("{model} ({cpus} CPUs)")
}

/// `git rev-parse --short HEAD`, with "-dirty" when tracked files have uncommitted
/// changes; "unknown" outside a git checkout.
pub fn git_commit() -> String {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "--short", "HEAD"]) {
        Some(h) if !h.is_empty() => {
            let dirty = run(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{h}-dirty")
            } else {
                h
            }
        }
        _ => "unknown".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(name: &str) -> Scenario {
        let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
            .join("scenarios")
            .join(name);
        Scenario::load(path).unwrap()
    }

    #[test]
    fn bench_tiny_config_reports_positive_finite_figures() {
        for name in ["dual_arm_large_box.ron", "single_arm_small_box.ron"] {
            let mut cfg = BenchConfig::new(scenario(name));
            cfg.envs = 16;
            cfg.envs_per_world = 4;
            cfg.seconds = 0.2;
            cfg.warmup_ticks = 50;
            cfg.rounds = 2;
            let r = run_bench(&cfg).unwrap();
            assert_eq!((r.envs, r.k, r.threads), (16, 4, 2));
            for t in [r.pipeline, r.pipeline_1thread, r.bare, r.bare_1thread] {
                for v in [t.seconds, t.env_steps_per_s, t.decisions_per_s] {
                    assert!(v.is_finite() && v > 0.0, "{name}: {t:?}");
                }
                assert!(t.episodes_per_s.is_finite() && t.episodes_per_s >= 0.0);
            }
            for v in [
                r.ratio,
                r.ratio_1thread,
                r.scaling,
                r.bare_scaling,
                r.stage_coverage,
            ] {
                assert!(v.is_finite() && v > 0.0, "{name}: {v}");
            }
            // RSS is process-wide (other tests run alongside): only sane, not positive.
            assert!(r.memory_per_env_bytes.is_finite() && r.memory_per_env_bytes >= 0.0);
            assert!(r.bare_memory_per_env_bytes.is_finite());
            assert_eq!(r.stages.len(), STAGE_COUNT);
            let sum: f64 = r.stages.iter().map(|s| s.percent).sum();
            assert!((sum - 100.0).abs() < 1e-6, "{sum}");
            assert!(r
                .stages
                .iter()
                .any(|s| s.stage == "physics_step" && s.percent > 0.0));
            let j = r.to_json();
            for key in [
                "ratio",
                "scaling",
                "pipeline",
                "bare",
                "stages",
                "memory_per_env_bytes",
                "commit",
                "cpu",
                "k",
                "threads",
                "envs",
            ] {
                assert!(j.get(key).is_some(), "missing {key}");
            }
            assert!(r.table().contains(&r.scenario));
        }
    }

    #[test]
    fn bench_rejects_empty_config() {
        let mut cfg = BenchConfig::new(scenario("single_arm_small_box.ron"));
        cfg.envs = 0;
        assert!(run_bench(&cfg).is_err());
        cfg.envs = 4;
        cfg.seconds = 0.0;
        assert!(run_bench(&cfg).is_err());
    }
}
