//! Statistics over seeds (docs/physics.md section 8): means with Student-t 95% confidence intervals,
//! and Gumbel extremes fitted by moments.

use statrs::distribution::{ContinuousCDF, StudentsT};

/// Mean and sample standard deviation (n - 1).
pub fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        return (mean, f64::NAN);
    }
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// Mean and the half-width of its 95% confidence interval, t_{N-1, 0.975} s / sqrt(N)
/// (NaN for a single seed).
pub fn mean_ci95(x: &[f64]) -> (f64, f64) {
    let (mean, sd) = mean_sd(x);
    if x.len() < 2 {
        return (mean, f64::NAN);
    }
    let t = StudentsT::new(0.0, 1.0, (x.len() - 1) as f64)
        .unwrap()
        .inverse_cdf(0.975);
    (mean, t * sd / (x.len() as f64).sqrt())
}

/// Gumbel fit of per-seed maxima by moments: b = sqrt(6) s / pi, a = mean - 0.5772 b.
/// Returns (most probable maximum a, 90th percentile a + 2.25 b).
pub fn gumbel_mpm_p90(maxima: &[f64]) -> (f64, f64) {
    let (mean, sd) = mean_sd(maxima);
    if maxima.len() < 2 {
        return (mean, f64::NAN);
    }
    let b = 6f64.sqrt() * sd / std::f64::consts::PI;
    let a = mean - 0.577_215_664_9 * b;
    (a, a - b * (-(0.9f64.ln())).ln())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_interval_matches_tables() {
        // t_{4, 0.975} = 2.776 (standard tables); data with s = 1, N = 5.
        let x = [-1.2649, -0.6325, 0.0, 0.6325, 1.2649];
        let (m, h) = mean_ci95(&x);
        assert!(m.abs() < 1e-12);
        assert!((h - 2.776 / 5f64.sqrt()).abs() < 2e-3, "{h}");
    }

    #[test]
    fn gumbel_p90_quantile() {
        // For a Gumbel variable the 0.9 quantile is a + b (-ln(-ln 0.9)) = a + 2.2504 b.
        let x = [1.0, 2.0, 3.0, 4.0];
        let (a, p90) = gumbel_mpm_p90(&x);
        let (_, s) = mean_sd(&x);
        let b = 6f64.sqrt() * s / std::f64::consts::PI;
        assert!((p90 - a - 2.2504 * b).abs() < 1e-3);
    }
}
