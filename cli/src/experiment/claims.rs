//! The claims on each reference scenario, rows of the report's claims table: the
//! thesis's statement, what it reported, what was measured here and the verdict.

use crate::stats::{Estimate, SignTest};
use wholearm::eval::Summary;
use wholearm::scenario::TrainingCase;

use super::groups::Group;
use super::report::{pm, verdict};
use super::tables::Section;

/// The scenario's claims, in the report's order: learned policies beat base, failure
/// modes, (dual-arm) n = 2 never beats base, the wholearm defaults beat base on every
/// seed, multiple beats single, most learning in the first pass.
pub(super) fn push_scenario_claims(sec: &Section<'_>, claims: &mut Vec<String>) {
    claims.push(beats_base(sec));
    claims.push(failure_modes(sec));
    if sec.label == "dual" {
        claims.push(two_divisions(sec));
    }
    if let Some(w) = sec.wholearm() {
        claims.push(wholearm_beats_base(sec, w));
    }
    claims.push(multiple_beats_single(sec));
    claims.push(first_pass(sec));
}

/// Learned policies beat the base policy, paired by seed, on success and return.
fn beats_base(sec: &Section<'_>) -> String {
    let (sc, label, cfg, base) = (sec.sc, sec.label, sec.cfg, &sec.base);
    let thesis = sec.thesis();
    let beats: Vec<(String, bool, bool)> = thesis
        .iter()
        .map(|g| {
            let (s, e) = (g.final_success(), g.final_return());
            let ts = SignTest::of(&s, &vec![base.success_rate; s.len()]);
            let tr = SignTest::of(&e, &vec![base.mean_return; e.len()]);
            (
                format!("{} n={}", g.case.name(), g.n),
                ts.wins > ts.losses && ts.p_value < 0.05,
                tr.wins > tr.losses && tr.p_value < 0.05,
            )
        })
        .collect();
    let both = beats.iter().filter(|b| b.1 && b.2).count();
    let ret_only = beats.iter().filter(|b| !b.1 && b.2).count();
    let thesis_reported = if label == "dual" {
        "base far below the learned policies (Fig 4-2a); n = 2 never better than base, n > 2 better (Fig 4-6)"
    } else {
        "learned policies above base; multiple best (Fig 4-2b); noisy, some (case, n) below base in success but all above in return (Figs 4-7, 4-8)"
    };
    format!(
        "| {}: learned policies beat the base policy (success and return) | {thesis_reported} | thesis configuration after {} passes: {both} of {} (case, n) significantly above base on both (sign test p < 0.05, {} seeds), {ret_only} on return only | {} |",
        sc.name,
        cfg.passes,
        beats.len(),
        cfg.seeds,
        if 2 * both >= beats.len() { "reproduced" } else if both + ret_only > 0 { "partly" } else { "not reproduced" }
    )
}

/// Failure modes: the thesis's dual-arm base failed only by links touching, its learned
/// policies only by time-outs; single-arm failures were time-outs and pushing the
/// object out of reach.
fn failure_modes(sec: &Section<'_>) -> String {
    let (sc, label, base) = (sec.sc, sec.label, &sec.base);
    let thesis = sec.thesis();
    let modes = |g: &Group| {
        let k = g.runs.len().max(1) as f64;
        let f = |m: &dyn Fn(&Summary) -> u32| {
            g.runs.iter().map(|r| m(&r.summary) as f64).sum::<f64>() / k
        };
        (
            f(&|s| s.failures.timeout),
            f(&|s| s.failures.arms_touch),
            f(&|s| s.failures.too_far),
        )
    };
    let learned: Vec<String> = thesis
        .iter()
        .map(|g| {
            let (t, a, f) = modes(g);
            format!("{} n={}: {t:.0}/{a:.0}/{f:.0}", g.case.name(), g.n)
        })
        .collect();
    let (lt, la, lf) = thesis.iter().fold((0.0, 0.0, 0.0), |acc, g| {
        let (t, a, f) = modes(g);
        (acc.0 + t, acc.1 + a, acc.2 + f)
    });
    let (reported, ok) = if label == "dual" {
        (
            "base fails only by links touching; learned policies only by time-outs; never too far (§4.1.3)",
            base.failures.timeout == 0 && base.failures.too_far == 0 && lt > la && lf == 0.0,
        )
    } else {
        (
            "time-outs and object too far; base mostly too far (§4.1.3)",
            base.failures.too_far > 0 && lf > 0.0,
        )
    };
    format!(
        "| {}: failure modes | {reported} | base time-out/arms/too-far {}/{}/{}; thesis configuration, mean per seed: {} | {} |",
        sc.name,
        base.failures.timeout,
        base.failures.arms_touch,
        base.failures.too_far,
        learned.join("; "),
        verdict(ok)
    )
}

/// (Dual-arm) n = 2 never beats the base policy, n > 2 does (Fig 4-6).
fn two_divisions(sec: &Section<'_>) -> String {
    let (sc, cfg, base) = (sec.sc, sec.cfg, &sec.base);
    let thesis = sec.thesis();
    let above = |g: &Group| Estimate::of(&g.final_success()).mean > base.success_rate;
    let two: Vec<&&Group> = thesis.iter().filter(|g| g.n == 2).collect();
    let more: Vec<&&Group> = thesis.iter().filter(|g| g.n > 2).collect();
    let txt: Vec<String> = thesis
        .iter()
        .map(|g| {
            format!(
                "{} n={} {:.0} %",
                g.case.name(),
                g.n,
                100.0 * Estimate::of(&g.final_success()).mean
            )
        })
        .collect();
    format!(
        "| {}: n = 2 never beats the base policy, n > 2 does | Fig 4-6 | mean success after {} passes (base {:.0} %): {} | {} |",
        sc.name,
        cfg.passes,
        100.0 * base.success_rate,
        txt.join("; "),
        verdict(!two.is_empty() && two.iter().all(|g| !above(g)) && more.iter().all(|g| above(g)))
    )
}

/// The wholearm defaults beat the base policy on every seed.
fn wholearm_beats_base(sec: &Section<'_>, w: &Group) -> String {
    let (sc, base) = (sec.sc, &sec.base);
    let s = Estimate::of(&w.final_success());
    let above = w
        .final_success()
        .iter()
        .filter(|&&x| x > base.success_rate)
        .count();
    let above_r = w
        .final_return()
        .iter()
        .filter(|&&x| x > base.mean_return)
        .count();
    format!(
        "| {}: (wholearm) the default learner beats the base policy on every seed | — | success {} % (min {:.0} %) against base {:.0} %; above base on {above} / {} seeds in success, {above_r} / {} in return | {} |",
        sc.name,
        pm(&s, 100.0, 1),
        100.0 * s.min,
        100.0 * base.success_rate,
        w.runs.len(),
        w.runs.len(),
        if above == w.runs.len() && above_r == w.runs.len() { "holds" } else { "does not hold" }
    )
}

/// Multiple training beats single training, paired by (n, seed).
fn multiple_beats_single(sec: &Section<'_>) -> String {
    let (sc, label, grids) = (sec.sc, sec.label, sec.grids);
    let thesis = sec.thesis();
    let (mut ms, mut ss) = (Vec::new(), Vec::new());
    let mut per_n = Vec::new();
    for &n in grids {
        let pick = |case| thesis.iter().find(|g| g.case == case && g.n == n);
        if let (Some(m), Some(s)) = (pick(TrainingCase::Multiple), pick(TrainingCase::Single)) {
            let (a, b) = (m.final_success(), s.final_success());
            let t = SignTest::of(&a, &b);
            per_n.push(format!(
                "n={n}: {:.0} vs {:.0} %, {}–{} (p {:.3})",
                100.0 * Estimate::of(&a).mean,
                100.0 * Estimate::of(&b).mean,
                t.wins,
                t.losses,
                t.p_value
            ));
            ms.extend(a);
            ss.extend(b);
        }
    }
    let pooled = SignTest::of(&ms, &ss);
    format!(
        "| {}: multiple training beats single training | {} | success, multiple vs single, paired by seed: {}; pooled over every (n, seed) {}–{} (ties {}), sign test p = {:.3} | {} |",
        sc.name,
        if label == "dual" { "both learned policies far above base; no clear order (Fig 4-2a)" } else { "multiple best in success and return (Fig 4-2b)" },
        per_n.join("; "),
        pooled.wins,
        pooled.losses,
        pooled.ties,
        pooled.p_value,
        verdict(pooled.wins > pooled.losses && pooled.p_value < 0.05)
    )
}

/// Most learning in the first pass: share of the final gain over base reached after
/// pass 1, per seed, for every thesis (case, n) whose final gain is positive.
fn first_pass(sec: &Section<'_>) -> String {
    let (sc, base) = (sec.sc, &sec.base);
    let thesis = sec.thesis();
    let mut shares = Vec::new();
    for g in &thesis {
        for r in &g.runs {
            let first = r.passes.first().and_then(|p| p.greedy.as_ref());
            let last = r.passes.last().and_then(|p| p.greedy.as_ref());
            if let (Some(f), Some(l)) = (first, last) {
                let gain = l.mean_return - base.mean_return;
                if gain > 1e-9 {
                    shares.push(((f.mean_return - base.mean_return) / gain).clamp(-1.0, 1.0));
                }
            }
        }
    }
    let sh = Estimate::of(&shares);
    format!(
        "| {}: most learning happens in the first episode | curves peak or converge after one episode (§4.1.5) | share of the final gain in mean return over base reached after pass 1 (clamped to [−1, 1]), over the {} (case, n, seed) runs of the thesis configuration that end above base: {} | {} |",
        sc.name,
        sh.n,
        if sh.n > 0 { pm(&sh, 1.0, 2) } else { "none".into() },
        verdict(sh.n > 0 && sh.mean - sh.ci95 > 0.5)
    )
}

/// Learning time (Fig 4-5) grows with the training starts, the passes and n: per
/// (case, n), cumulative seconds after the last pass.
pub(super) fn push_learning_time(sec: &Section<'_>, claims: &mut Vec<String>) {
    let (sc, grids, cfg) = (sec.sc, sec.grids, sec.cfg);
    let thesis = sec.thesis();
    let time_at = |case, n| {
        thesis.iter().find(|g| g.case == case && g.n == n).map(|g| {
            Estimate::of(
                &g.runs
                    .iter()
                    .filter_map(|r| r.passes.last().map(|p| p.train_secs))
                    .collect::<Vec<_>>(),
            )
        })
    };
    let (lo, hi) = (grids[0], grids[grids.len() - 1]);
    if let (Some(sl), Some(ml), Some(mh)) = (
        time_at(TrainingCase::Single, lo),
        time_at(TrainingCase::Multiple, lo),
        time_at(TrainingCase::Multiple, hi),
    ) {
        claims.push(format!(
            "| {}: learning time grows with the training starts, the passes and n | multiple > single; more episodes and more tiles take longer (Fig 4-5) | after {} passes, training time per run (a batch's ÷ its seeds): single n={lo} {:.3} s, multiple n={lo} {:.3} s, multiple n={hi} {:.3} s | {} |",
            sc.name,
            cfg.passes,
            sl.mean,
            ml.mean,
            mh.mean,
            verdict(ml.mean > sl.mean && mh.mean >= ml.mean)
        ));
    }
}
