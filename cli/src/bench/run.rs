//! The measurement: build the pipeline and the bare loop over one packing, warm both up,
//! then time them in interleaved rounds (see the [module documentation](super)).

use std::time::{Duration, Instant};

use super::bare::BareLoop;
use super::procfs::{
    cpu_model, cpu_seconds, git_commit, load_average, resident_bytes, resident_bytes_trimmed,
};
use super::{BenchConfig, BenchReport, StageShare, Throughput};
use wholearm::engine::{Engine, EngineConfig, LearnerPlan, PolicyKind, RunStats, StartPlan};
use wholearm::scenario::Scenario;
use wholearm::shard::ShardPhysics;
use wholearm::step::PARALLEL_COLOUR_THRESHOLD;
use wholearm::systems::{Stage, STAGE_COUNT};

/// The learners of the measured pipeline: with `PolicyKind::Learner`, one tile-coded
/// SARSA(λ) learner per shard (the scenario's learner settings, one tiling of its n,
/// hashed into [`BENCH_HASH_SIZE`] weights per action so memory stays per-shard small,
/// ε = 1 so the actions are uniformly random like the bare loop's), shared by the
/// shard's envs and updated at every decision — or, with `shared`, one such learner for
/// all `envs` ([`LearnerPlan::Shared`]).
fn bench_learners(
    sc: &Scenario,
    policy: PolicyKind,
    shards: usize,
    envs: usize,
    shared: bool,
) -> anyhow::Result<LearnerPlan> {
    if !matches!(policy, PolicyKind::Learner { .. }) {
        return Ok(LearnerPlan::None);
    }
    let mut spec = sc.learner.clone();
    spec.features = wholearm::learner::FeatureKind::Tiles;
    spec.tilings = 1;
    spec.hash_size = Some(BENCH_HASH_SIZE);
    // Random actions, as in the bare loop, with every SARSA(λ) update still applied.
    spec.epsilon = wholearm::learner::Epsilon::Constant(1.0);
    let l = spec.build(sc)?;
    Ok(if shared {
        LearnerPlan::Shared {
            learners: vec![l],
            of_env: vec![0; envs],
        }
    } else {
        LearnerPlan::PerShard(vec![l; shards])
    })
}

/// Weights per action of each benchmark learner.
pub const BENCH_HASH_SIZE: usize = 4096;

/// Runs the benchmark described by `cfg` (see the [module documentation](super)).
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
    let plan = StartPlan::cycle(sc.test_region.starts(sc.test_region.rotation), cfg.envs);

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
                cfg.envs,
                cfg.shared_learner,
            )?,
        },
    )?;
    if cfg.stock_colours {
        for s in &mut engine.shards {
            stock_colours(&mut s.world.resource_mut::<ShardPhysics>().params);
        }
    }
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
    if cfg.stock_colours {
        for s in &mut bare.shards {
            stock_colours(&mut s.phys.params);
        }
    }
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
            e.run_ticks_on(&pool_1, chunk)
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
        policy: match (cfg.policy, cfg.shared_learner) {
            (PolicyKind::Learner { .. }, true) => format!("{}, one shared learner", cfg.policy),
            (PolicyKind::Learner { .. }, false) => format!("{}, one per world", cfg.policy),
            (p, _) => p.to_string(),
        },
        exact: !cfg.stock_colours && k <= wholearm::engine::EXACT_ENVS_PER_WORLD,
        colours: if cfg.stock_colours {
            "stock (64 joints / 32 chunks)".into()
        } else {
            format!("all parallel (threshold {PARALLEL_COLOUR_THRESHOLD})")
        },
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

/// rapier's own parallel-colour thresholds.
fn stock_colours(params: &mut rapier2d::prelude::IntegrationParameters) {
    params.min_parallel_color_joints =
        rapier2d::prelude::IntegrationParameters::default_min_parallel_color_joints();
    params.min_parallel_color_contact_chunks =
        rapier2d::prelude::IntegrationParameters::default_min_parallel_color_contact_chunks();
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
