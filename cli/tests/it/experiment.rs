//! `experiment thesis` on a tiny configuration: every file is written, the report's
//! first line reproduces the run, and its tables follow from the CSV files.

use std::path::Path;

use wholearm_cli::experiment::{planned_passes, run_thesis, ThesisConfig};

fn root(p: &str) -> std::path::PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join(p)
}

fn csv(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn tiny_thesis_experiment_writes_a_consistent_report() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = ThesisConfig {
        dual: root("scenarios/dual_arm_large_box.ron"),
        single: root("scenarios/single_arm_small_box.ron"),
        long_rectangle: root("scenarios/dual_arm_long_rectangle.ron"),
        seeds: 2,
        passes: 2,
        wholearm_passes: Some(2),
        grids: Some(vec![2, 3]),
        test_grid: Some(3),
        out: dir.path().to_path_buf(),
        threads: 2,
        envs_per_world: wholearm::engine::EXACT_ENVS_PER_WORLD,
    };
    let passes = std::sync::atomic::AtomicU64::new(0);
    let report = run_thesis(&cfg, &|_| {
        passes.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(
        passes.into_inner(),
        planned_passes(&cfg).unwrap(),
        "progress count"
    );
    let text = std::fs::read_to_string(&report).unwrap();
    // The first line is the command that reproduces the report, every option written.
    assert_eq!(
        text.lines().next(),
        Some(format!("Reproduce with `{}`.", cfg.command()).as_str())
    );
    assert!(text.contains("# wholearm: the thesis's simulation experiments"));
    assert!(cfg.command().contains("--seeds 2 --passes 2"));
    assert!(text.contains("## Claims"));
    for label in ["dual", "single"] {
        let fin = csv(&dir.path().join(format!("{label}_final.csv")));
        // Header, 2 cases × 2 grids of the thesis configuration, the defaults.
        assert_eq!(fin.len(), 1 + 4 + 1, "{label}_final.csv");
        let h = &fin[0];
        let col = |name: &str| h.iter().position(|c| c == name).unwrap();
        for row in &fin[1..] {
            let mean: f64 = row[col("success_mean")].parse().unwrap();
            let ci: f64 = row[col("success_ci95")].parse().unwrap();
            // The report prints the same figure the CSV holds.
            let cell = format!("{:.1} ± {:.1}", 100.0 * mean, 100.0 * ci);
            assert!(text.contains(&cell), "{label}: {cell} not in the report");
            assert!((0.0..=1.0).contains(&mean));
        }
        // Every run after every evaluated pass: 2 × 2 × 2 seeds × 2 passes + 2 seeds × 2.
        let runs = csv(&dir.path().join(format!("{label}_runs.csv")));
        assert_eq!(runs.len(), 1 + 16 + 4, "{label}_runs.csv");
        // The aggregated curve is the mean of the runs.
        let learn = csv(&dir.path().join(format!("{label}_learning.csv")));
        let lh = &learn[0];
        let lcol = |name: &str| lh.iter().position(|c| c == name).unwrap();
        let rh = &runs[0];
        let rcol = |name: &str| rh.iter().position(|c| c == name).unwrap();
        for row in &learn[1..] {
            let key = |r: &Vec<String>, c: &dyn Fn(&str) -> usize| {
                (
                    r[c("config")].clone(),
                    r[c("case")].clone(),
                    r[c("n")].clone(),
                    r[c("pass")].clone(),
                )
            };
            let k = key(row, &lcol);
            let vals: Vec<f64> = runs[1..]
                .iter()
                .filter(|r| key(r, &rcol) == k)
                .map(|r| r[rcol("success")].parse().unwrap())
                .collect();
            assert_eq!(vals.len(), 2, "{k:?}");
            let mean: f64 = row[lcol("success_mean")].parse().unwrap();
            assert!(
                (mean - vals.iter().sum::<f64>() / 2.0).abs() < 1e-12,
                "{k:?}"
            );
        }
        let maps = csv(&dir.path().join(format!("{label}_maps.csv")));
        // base, thesis single, thesis multiple, defaults: 9 test points each.
        assert_eq!(maps.len(), 1 + 4 * 9, "{label}_maps.csv");
        for fig in [
            "outcomes",
            "terminal",
            "time",
            "success_single",
            "return_multiple",
        ] {
            let svg =
                std::fs::read_to_string(dir.path().join(format!("{label}_{fig}.svg"))).unwrap();
            assert!(svg.contains("<svg"), "{label}_{fig}.svg");
        }
    }
    let rot = csv(&dir.path().join("rotations.csv"));
    // 3 scenarios × (base + thesis multiple + defaults) × 3 rotations.
    assert_eq!(rot.len(), 1 + 27);
    assert!(dir.path().join("fig4-1_rbf_vs_tiles.csv").is_file());
}
