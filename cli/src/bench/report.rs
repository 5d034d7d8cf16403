//! What a benchmark run measured, and how it is printed: the counts and rates of each
//! measurement, the stage shares, the table `wholearm bench` prints and its JSON.

use serde::Serialize;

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
    /// Adds a measured segment: `secs` of wall time, `cpu` s of process CPU time and
    /// the counts; the rates are recomputed.
    pub(crate) fn add(&mut self, secs: f64, cpu: f64, steps: u64, decisions: u64, episodes: u64) {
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
    /// Stage name ([`wholearm::systems::Stage::name`]).
    pub stage: &'static str,
    /// Share of the summed stage time, %.
    pub percent: f64,
    /// Thread time per env physics step, µs.
    pub us_per_env_step: f64,
}

/// Everything [`run_bench`](super::run_bench) measured.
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
    /// rapier's parallel-colour thresholds in both loops.
    pub colours: String,
    /// Whether every env of the pipeline runs bit for bit as alone (K at most
    /// [`wholearm::engine::EXACT_ENVS_PER_WORLD`] with wholearm's colour thresholds).
    pub exact: bool,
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

/// The measurements of one scenario side by side, one row per (envs, K): the pipeline and
/// its bare twin (`threads` and 1 thread, per CPU-second), the ratio, the speed per
/// CPU-second against the first row, and whether envs at that K run bit for bit as alone.
pub fn k_table(reports: &[BenchReport]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let Some(first) = reports.first() else {
        return s;
    };
    let t = first.threads;
    let _ = writeln!(
        s,
        "wholearm bench: {} side by side (env steps/s; {t} thr)",
        first.scenario
    );
    let _ = writeln!(
        s,
        "  {:>6} {:>5} {:>6} {:>12} {:>12} {:>12} {:>12} {:>7} {:>9} {:>9}",
        "envs",
        "K",
        "exact",
        format!("pipe {t} thr"),
        format!("bare {t} thr"),
        "pipe 1 thr",
        "pipe /CPU-s",
        "ratio",
        "ratio CPU",
        "× first"
    );
    let base = first.pipeline.env_steps_per_cpu_s.max(1e-12);
    for r in reports {
        let _ = writeln!(
            s,
            "  {:>6} {:>5} {:>6} {:>12.0} {:>12.0} {:>12.0} {:>12.0} {:>7.3} {:>9.3} {:>9.2}",
            r.envs,
            r.k,
            if r.exact { "yes" } else { "no" },
            r.pipeline.env_steps_per_s,
            r.bare.env_steps_per_s,
            r.pipeline_1thread.env_steps_per_s,
            r.pipeline.env_steps_per_cpu_s,
            r.ratio,
            r.ratio_cpu,
            r.pipeline.env_steps_per_cpu_s / base
        );
    }
    s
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
        let _ = writeln!(s, "  rapier colours {}", self.colours);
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
            "colours": self.colours,
            "exact": self.exact,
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

/// One row of a flatness check: envs, K and the pipeline's env steps per CPU-second.
pub type FlatRow = (usize, usize, f64);

/// The `bench --flat MIN` check: for every K, each row's env steps per CPU-second
/// against the row with the fewest envs at that K. Returns the lines to print and
/// whether every row is at least `min` of its baseline (a K measured at one count only
/// has nothing to compare and passes; a NaN rate counts as none).
pub fn flatness(rows: &[FlatRow], min: f64) -> (String, bool) {
    use std::fmt::Write;
    let mut ks: Vec<usize> = rows.iter().map(|r| r.1).collect();
    ks.sort_unstable();
    ks.dedup();
    let mut s = String::new();
    let mut ok = true;
    for k in ks {
        let at_k: Vec<&FlatRow> = rows.iter().filter(|r| r.1 == k).collect();
        let Some(base) = at_k.iter().min_by_key(|r| r.0) else {
            continue;
        };
        let (worst, worst_envs) = at_k
            .iter()
            .map(|r| ((r.2 / base.2.max(1e-12)).max(0.0), r.0))
            .fold(
                (f64::INFINITY, base.0),
                |a, b| if b.0 < a.0 { b } else { a },
            );
        let most = at_k.iter().map(|r| r.0).max().unwrap_or(base.0);
        let pass = worst >= min;
        ok &= pass;
        let _ = writeln!(
            s,
            "  flat at K = {k}: {} → {most} envs, lowest {worst:.3} of {} envs' steps per \
             CPU-second (at {worst_envs} envs; at least {min:.2}): {}",
            base.0,
            base.0,
            if pass { "ok" } else { "NOT FLAT" }
        );
    }
    (s, ok)
}

#[cfg(test)]
mod flat_tests {
    use super::flatness;

    #[test]
    fn each_k_is_held_to_its_fewest_envs() {
        let rows = [
            (256, 16, 100.0),
            (4096, 16, 85.0),
            (16384, 16, 81.0),
            (256, 1, 50.0),
            (16384, 1, 30.0),
        ];
        let (text, ok) = flatness(&rows, 0.8);
        assert!(!ok, "K = 1 falls to 0.6: {text}");
        assert!(
            text.contains("flat at K = 16: 256 → 16384 envs, lowest 0.810"),
            "{text}"
        );
        assert!(
            text.contains("K = 1") && text.contains("NOT FLAT"),
            "{text}"
        );
        let (text, ok) = flatness(&rows[..3], 0.8);
        assert!(ok, "{text}");
        assert!(!flatness(&rows[..3], 0.85).1);
    }

    #[test]
    fn a_k_measured_once_passes_and_nan_fails() {
        assert!(flatness(&[(1024, 16, 10.0)], 0.8).1);
        assert!(!flatness(&[(16, 16, 10.0), (64, 16, f64::NAN)], 0.8).1);
    }
}
