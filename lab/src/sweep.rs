//! `wholearm sweep`: the same training over a list of seeds, with the base policy beside
//! it and mean ± 95 % confidence intervals over the seeds.
//!
//! Every seed's run is exactly `wholearm train --seed S` with the same settings (its
//! files are written under `seed-S/`); the aggregate (`sweep.json`, `sweep.csv`,
//! `sweep_curve.csv`, `sweep.svg`) is computed from those runs only.

use std::path::Path;

use anyhow::Context;
use serde::Serialize;

use crate::plot::{line_chart, Series};
use crate::report::{write_curve, write_results};
use crate::stats::{Estimate, SignTest};
use wholearm::engine::EpisodeRecord;
use wholearm::eval::{evaluate_base, remove_stale, write_atomic, Summary};
use wholearm::scenario::Scenario;
use wholearm::train::{save_policy, train_seeds, Divergence, TrainOptions, TrainRun};

/// The runs of a sweep and the base policy's evaluation.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The scenario as trained (overrides applied).
    pub scenario: Scenario,
    /// One run per seed, in the order given.
    pub runs: Vec<TrainRun>,
    /// The base policy over the test points.
    pub base: Summary,
    /// Its episodes.
    pub base_records: Vec<EpisodeRecord>,
}

/// One seed's figures in `sweep.csv` / `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedRow {
    /// The seed.
    pub seed: u64,
    /// Greedy success rate over the test points.
    pub success: f64,
    /// Held-grasp rate: the share of the test points whose episode ends in a goal that
    /// passes the hold test (`None` with the hold test off).
    pub held: Option<f64>,
    /// Share of the test points whose episode reached force closure at some decision.
    pub closure: f64,
    /// Share of the test points whose episode ends in a goal that passes the lift
    /// verdict (`None` with the hold test off).
    pub lifted: Option<f64>,
    /// Greedy mean return (time-outs scored as failures).
    pub mean_return: f64,
    /// Failures by mode.
    pub timeout: u32,
    /// Arms-touch failures.
    pub arms_touch: u32,
    /// Object-too-far failures.
    pub too_far: u32,
    /// Mean actions per episode.
    pub mean_steps: f64,
    /// Where the seed's learner diverged (its policy is not saved; the figures are what
    /// its broken weights do). Absent when it did not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diverged: Option<Divergence>,
}

/// Mean ± CI of the greedy evaluation after one pass, over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CurvePoint {
    /// Pass, 1-based.
    pub pass: usize,
    /// Success rate over the seeds.
    pub success: Estimate,
    /// Mean return over the seeds.
    pub mean_return: Estimate,
}

/// The aggregate of a sweep (`sweep.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepSummary {
    /// Scenario name.
    pub scenario: String,
    /// Training case.
    pub case: String,
    /// Passes per run.
    pub passes: usize,
    /// Time-out semantics trained with.
    pub timeout: String,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// Base policy success rate (deterministic: one value).
    pub base_success: f64,
    /// Base policy mean return.
    pub base_return: f64,
    /// Base policy held-grasp rate (`None` with the hold test off).
    pub base_held: Option<f64>,
    /// Learned success over the seeds.
    pub success: Estimate,
    /// Learned held-grasp rate over the seeds (`None` with the hold test off).
    pub held: Option<Estimate>,
    /// Learned closure rate over the seeds.
    pub closure: Estimate,
    /// Learned lift-verdict rate over the seeds (`None` with the hold test off).
    pub lifted: Option<Estimate>,
    /// Learned mean return over the seeds.
    pub mean_return: Estimate,
    /// Seeds whose success is above the base policy's.
    pub seeds_above_base_success: usize,
    /// Seeds whose mean return is above the base policy's.
    pub seeds_above_base_return: usize,
    /// Sign test of learned against base success, seed by seed.
    pub sign_success: SignTest,
    /// Sign test of learned against base return.
    pub sign_return: SignTest,
    /// Per seed.
    pub per_seed: Vec<SeedRow>,
    /// Greedy success and return per pass, where every run was evaluated.
    pub curve: Vec<CurvePoint>,
}

/// Trains `scenario` once per seed and evaluates the base policy beside it.
pub fn run_sweep(
    scenario: &Scenario,
    seeds: &[u64],
    opts: &TrainOptions,
    on_pass: &(dyn Fn(&wholearm::train::PassReport) + Sync),
) -> anyhow::Result<Sweep> {
    let (base_records, base) =
        evaluate_base(scenario, scenario.test_region.rotation, opts.threads)?;
    let runs = train_seeds(scenario, seeds, opts, on_pass)?;
    Ok(Sweep {
        scenario: scenario.clone(),
        runs,
        base,
        base_records,
    })
}

impl Sweep {
    /// The aggregate over the seeds.
    pub fn summary(&self) -> SweepSummary {
        let per_seed: Vec<SeedRow> = self
            .runs
            .iter()
            .map(|r| SeedRow {
                seed: r.seed,
                success: r.summary.success_rate,
                held: r.summary.hold_rate,
                closure: r.summary.closure_rate,
                lifted: r.summary.lift_rate,
                mean_return: r.summary.mean_return,
                timeout: r.summary.failures.timeout,
                arms_touch: r.summary.failures.arms_touch,
                too_far: r.summary.failures.too_far,
                mean_steps: r.summary.mean_steps,
                diverged: r.diverged,
            })
            .collect();
        let success: Vec<f64> = per_seed.iter().map(|r| r.success).collect();
        let held: Option<Vec<f64>> = per_seed.iter().map(|r| r.held).collect();
        let lifted: Option<Vec<f64>> = per_seed.iter().map(|r| r.lifted).collect();
        let closure: Vec<f64> = per_seed.iter().map(|r| r.closure).collect();
        let ret: Vec<f64> = per_seed.iter().map(|r| r.mean_return).collect();
        let n = per_seed.len();
        let base_s = vec![self.base.success_rate; n];
        let base_r = vec![self.base.mean_return; n];
        let passes = self.runs.first().map_or(0, |r| r.passes.len());
        let curve = (0..passes)
            .filter_map(|p| {
                let g: Option<Vec<&Summary>> = self
                    .runs
                    .iter()
                    .map(|r| r.passes.get(p).and_then(|x| x.greedy.as_ref()))
                    .collect();
                let g = g?;
                let s: Vec<f64> = g.iter().map(|x| x.success_rate).collect();
                let m: Vec<f64> = g.iter().map(|x| x.mean_return).collect();
                Some(CurvePoint {
                    pass: p + 1,
                    success: Estimate::of(&s),
                    mean_return: Estimate::of(&m),
                })
            })
            .collect();
        SweepSummary {
            scenario: self.scenario.name.clone(),
            case: self.scenario.learner.case.name().to_string(),
            passes,
            timeout: format!("{:?}", self.scenario.control.timeout).to_lowercase(),
            seeds: self.runs.iter().map(|r| r.seed).collect(),
            base_success: self.base.success_rate,
            base_return: self.base.mean_return,
            base_held: self.base.hold_rate,
            success: Estimate::of(&success),
            held: held.map(|h| Estimate::of(&h)),
            closure: Estimate::of(&closure),
            lifted: lifted.map(|h| Estimate::of(&h)),
            mean_return: Estimate::of(&ret),
            seeds_above_base_success: success
                .iter()
                .filter(|&&s| s > self.base.success_rate)
                .count(),
            seeds_above_base_return: ret.iter().filter(|&&r| r > self.base.mean_return).count(),
            sign_success: SignTest::of(&success, &base_s),
            sign_return: SignTest::of(&ret, &base_r),
            per_seed,
            curve,
        }
    }

    /// Writes every seed's files (`seed-S/`: policy, curve, greedy summary and
    /// episodes), the base policy's (`base/`), and the aggregate into `dir`.
    pub fn write(&self, dir: &Path) -> anyhow::Result<SweepSummary> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        write_atomic(
            &dir.join("config.ron"),
            self.scenario.to_ron_string().as_bytes(),
        )?;
        write_results(&dir.join("base"), &self.base, &self.base_records)?;
        for r in &self.runs {
            let d = dir.join(format!("seed-{}", r.seed));
            write_results(&d, &r.summary, &r.records)?;
            write_curve(&d, r)?;
            match (&r.learner, r.diverged) {
                (Some(l), None) => save_policy(&d.join("policy.bin"), &self.scenario, l)?,
                // Nothing to save, and every other file of the seed is written.
                (Some(_), Some(_)) => remove_stale(&d.join("policy.bin"))?,
                (None, _) => {}
            }
        }
        let s = self.summary();
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        let mut csv = String::from(
            "seed,success,mean_return,timeout,arms_touch,too_far,mean_steps,base_success,base_return,held,closure,lifted,base_held\n",
        );
        for r in &s.per_seed {
            csv.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                r.seed,
                r.success,
                r.mean_return,
                r.timeout,
                r.arms_touch,
                r.too_far,
                r.mean_steps,
                s.base_success,
                s.base_return,
                opt(r.held),
                r.closure,
                opt(r.lifted),
                opt(s.base_held),
            ));
        }
        write_atomic(&dir.join("sweep.csv"), csv.as_bytes())?;
        let mut curve = String::from(
            "pass,seeds,success_mean,success_ci95,success_min,success_max,return_mean,return_ci95,base_success,base_return\n",
        );
        for c in &s.curve {
            curve.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{}\n",
                c.pass,
                c.success.n,
                c.success.mean,
                c.success.ci95,
                c.success.min,
                c.success.max,
                c.mean_return.mean,
                c.mean_return.ci95,
                s.base_success,
                s.base_return
            ));
        }
        write_atomic(&dir.join("sweep_curve.csv"), curve.as_bytes())?;
        write_atomic(
            &dir.join("sweep.json"),
            serde_json::to_string_pretty(&s)?.as_bytes(),
        )?;
        if s.curve.len() >= 2 {
            let chart = |file: &str,
                         what: &str,
                         y_label: &str,
                         f: &dyn Fn(&CurvePoint) -> (f64, f64),
                         base: f64|
             -> anyhow::Result<()> {
                let (points, ci) = s
                    .curve
                    .iter()
                    .map(|c| {
                        let (m, ci) = f(c);
                        ((c.pass as f64, m), ci)
                    })
                    .unzip();
                let n = s.seeds.len();
                let learned = Series {
                    name: format!("learned ({}), bars: ±95% CI over {n} seeds", s.case),
                    points,
                    spread: Some(ci),
                };
                let base = Series {
                    name: "base policy".into(),
                    points: s.curve.iter().map(|c| (c.pass as f64, base)).collect(),
                    spread: None,
                };
                let title = format!("{}: {what}, mean ± 95% CI over {n} seeds", s.scenario);
                line_chart(&dir.join(file), &title, "pass", y_label, &[learned, base])
            };
            chart(
                "sweep_success.svg",
                "greedy success",
                "success over the test points (%)",
                &|c| (100.0 * c.success.mean, 100.0 * c.success.ci95),
                100.0 * s.base_success,
            )?;
            chart(
                "sweep_return.svg",
                "greedy mean return",
                "mean discounted return",
                &|c| (c.mean_return.mean, c.mean_return.ci95),
                s.base_return,
            )?;
        }
        Ok(s)
    }
}

impl SweepSummary {
    /// The seeds whose learner diverged, with where (empty when none did).
    pub fn diverged(&self) -> Vec<(u64, Divergence)> {
        self.per_seed
            .iter()
            .filter_map(|r| r.diverged.map(|d| (r.seed, d)))
            .collect()
    }

    /// A readable table: one line per seed, then the aggregate beside the base policy.
    pub fn table(&self) -> String {
        let mut t = format!(
            "scenario {} · case {} · {} passes · time-out {} · {} seeds\n  seed  success     held  closure  return    timeout arms_touch too_far\n",
            self.scenario,
            self.case,
            self.passes,
            self.timeout,
            self.seeds.len()
        );
        for r in &self.per_seed {
            t.push_str(&format!(
                "  {:>4}  {:>6.1}%  {:>7}  {:>6.1}%  {:>8.2}  {:>7} {:>10} {:>7}{}\n",
                r.seed,
                100.0 * r.success,
                r.held
                    .map_or("-".to_string(), |h| format!("{:.1}%", 100.0 * h)),
                100.0 * r.closure,
                r.mean_return,
                r.timeout,
                r.arms_touch,
                r.too_far,
                r.diverged
                    .map_or(String::new(), |d| format!("  {d}: no policy saved"))
            ));
        }
        t.push_str(&format!(
            "  learned success {:.1}% ± {:.1} (95% CI; min {:.1}%, max {:.1}%)  base {:.1}%  above base on {}/{} seeds (sign test p = {:.3})\n",
            100.0 * self.success.mean,
            100.0 * self.success.ci95,
            100.0 * self.success.min,
            100.0 * self.success.max,
            100.0 * self.base_success,
            self.seeds_above_base_success,
            self.seeds.len(),
            self.sign_success.p_value
        ));
        if let Some(h) = &self.held {
            t.push_str(&format!(
                "  learned held    {:.1}% ± {:.1} (95% CI; min {:.1}%, max {:.1}%)  base {}  (goals whose grasp passes the hold test, of all episodes)\n",
                100.0 * h.mean,
                100.0 * h.ci95,
                100.0 * h.min,
                100.0 * h.max,
                self.base_held.map_or("-".to_string(), |b| format!("{:.1}%", 100.0 * b)),
            ));
        }
        if let Some(l) = &self.lifted {
            t.push_str(&format!(
                "  learned lift    {:.1}% ± {:.1} (95% CI; min {:.1}%)  closure reached {:.1}% ± {:.1}\n",
                100.0 * l.mean,
                100.0 * l.ci95,
                100.0 * l.min,
                100.0 * self.closure.mean,
                100.0 * self.closure.ci95,
            ));
        }
        t.push_str(&format!(
            "  learned return  {:.2} ± {:.2} (95% CI; min {:.2})  base {:.2}  above base on {}/{} seeds (sign test p = {:.3})\n",
            self.mean_return.mean,
            self.mean_return.ci95,
            self.mean_return.min,
            self.base_return,
            self.seeds_above_base_return,
            self.seeds.len(),
            self.sign_return.p_value
        ));
        t
    }
}
