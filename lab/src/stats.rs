//! Statistics over seeds: mean with a Student-t 95 % confidence interval, and the
//! paired sign test used to compare two settings seed by seed.

use serde::Serialize;
use statrs::distribution::{Binomial, ContinuousCDF, DiscreteCDF, StudentsT};

/// Mean, spread and 95 % confidence interval of a sample (one value per seed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// Number of values.
    pub n: usize,
    /// Sample mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1 in the denominator; 0 for n < 2).
    pub sd: f64,
    /// Half-width of the two-sided 95 % Student-t interval of the mean (0 for n < 2).
    pub ci95: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl Estimate {
    /// The estimate of `values` (an empty sample gives NaN mean and bounds).
    pub fn of(values: &[f64]) -> Estimate {
        let n = values.len();
        if n == 0 {
            return Estimate {
                n,
                mean: f64::NAN,
                sd: f64::NAN,
                ci95: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let (sd, ci95) = if n >= 2 {
            let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            let sd = var.sqrt();
            (sd, t_975(n - 1) * sd / (n as f64).sqrt())
        } else {
            (0.0, 0.0)
        };
        Estimate {
            n,
            mean,
            sd,
            ci95,
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }

    /// `mean ± ci95` with `digits` decimals.
    pub fn pm(&self, digits: usize) -> String {
        format!("{:.digits$} ± {:.digits$}", self.mean, self.ci95)
    }
}

/// The 97.5 % quantile of Student's t with `df` degrees of freedom (≥ 1).
pub fn t_975(df: usize) -> f64 {
    StudentsT::new(0.0, 1.0, df.max(1) as f64)
        .map(|t| t.inverse_cdf(0.975))
        .unwrap_or(1.959_964)
}

/// The paired sign test of `a` against `b` (same length, paired by index): how often
/// `a` wins, loses and ties, and the exact two-sided p-value of the wins among the
/// non-tied pairs under "either is as likely to win".
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SignTest {
    /// Pairs where a > b.
    pub wins: usize,
    /// Pairs where a < b.
    pub losses: usize,
    /// Pairs where a == b.
    pub ties: usize,
    /// Two-sided exact binomial p-value (1 when every pair ties).
    pub p_value: f64,
}

impl SignTest {
    /// The test of `a` against `b`, pair by pair (extra values of the longer are ignored).
    pub fn of(a: &[f64], b: &[f64]) -> SignTest {
        let (mut wins, mut losses, mut ties) = (0, 0, 0);
        for (x, y) in a.iter().zip(b) {
            if x > y {
                wins += 1;
            } else if x < y {
                losses += 1;
            } else {
                ties += 1;
            }
        }
        let m = wins + losses;
        let p_value = if m == 0 {
            1.0
        } else {
            let k = wins.min(losses) as u64;
            let tail = Binomial::new(0.5, m as u64)
                .map(|d| d.cdf(k))
                .unwrap_or(1.0);
            (2.0 * tail).min(1.0)
        };
        SignTest {
            wins,
            losses,
            ties,
            p_value,
        }
    }
}
