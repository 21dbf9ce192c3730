//! Statistics over seeds (docs/physics.md section 8): means with Student-t 95% confidence intervals,
//! quantiles and histograms of the distribution over seeds, Gumbel extremes fitted by moments with
//! bootstrap intervals, and the narrow-band Gaussian maximum.

pub mod calibration;
pub mod summary;

use serde::Serialize;

use statrs::distribution::{ContinuousCDF, StudentsT};

/// Wilson score interval (95%) of a binomial proportion k / n (Wilson 1927, JASA 22; Brown, Cai
/// & DasGupta 2001, Statistical Science 16).
pub fn wilson95(k: u32, n: u32) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (n, p, z) = (n as f64, k as f64 / n as f64, 1.959_963_985);
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    [(c - h).max(0.0), (c + h).min(1.0)]
}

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

/// Seeds a mean needs for its 95% half-width t_{n-1} s / sqrt(n) to be at most `half_width`,
/// for a sample standard deviation `sd` (Student t; at least 2). `None` when no finite count
/// would do (zero target, or a non-finite `sd`).
pub fn seeds_for_half_width(sd: f64, half_width: f64) -> Option<u32> {
    if !(sd.is_finite() && half_width.is_finite() && half_width > 0.0) {
        return None;
    }
    if sd == 0.0 {
        return Some(2);
    }
    let half = |n: u32| StudentsT::new(0.0, 1.0, (n - 1) as f64).unwrap().inverse_cdf(0.975) * sd / (n as f64).sqrt();
    // Normal approximation first, then the smallest n the t quantile accepts.
    let mut n = ((1.96 * sd / half_width).powi(2).ceil() as u32).max(2);
    while n > 2 && half(n - 1) <= half_width {
        n -= 1;
    }
    while half(n) > half_width {
        n = n.checked_add(1)?;
    }
    Some(n)
}

/// Gumbel fit of per-seed maxima by moments: b = sqrt(6) s / pi, a = mean - 0.5772 b.
/// Returns (most probable maximum a, 90th percentile a + 2.25 b).
pub fn gumbel_mpm_p90(maxima: &[f64]) -> (f64, f64) {
    if maxima.len() < 2 {
        return (mean_sd(maxima).0, f64::NAN);
    }
    let g = Gumbel::fit(maxima);
    (g.mpm(), g.quantile(0.9))
}

/// Quantile `p` of sorted values, linear between order statistics (Hyndman-Fan type 7, as R and
/// NumPy by default).
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let (i, f) = (h.floor() as usize, h - h.floor());
    if i + 1 < sorted.len() {
        sorted[i] + f * (sorted[i + 1] - sorted[i])
    } else {
        sorted[i]
    }
}

/// A distribution over seeds: moments, quantiles and a histogram.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Distribution {
    pub n: usize,
    pub mean: f64,
    pub sd: f64,
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub min: f64,
    pub max: f64,
    pub histogram: Histogram,
}

/// Equal-width bins: `edges` has one more entry than `counts`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Histogram {
    pub edges: Vec<f64>,
    pub counts: Vec<u64>,
}

/// The distribution of `x` (non-finite values are left out), with ceil(sqrt(n)) bins, 5 to 30.
pub fn distribution(x: &[f64]) -> Distribution {
    let mut v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let (mean, sd) = if v.is_empty() {
        (f64::NAN, f64::NAN)
    } else {
        mean_sd(&v)
    };
    Distribution {
        n: v.len(),
        mean,
        sd,
        p50: quantile(&v, 0.5),
        p90: quantile(&v, 0.9),
        p99: quantile(&v, 0.99),
        min: v.first().copied().unwrap_or(f64::NAN),
        max: v.last().copied().unwrap_or(f64::NAN),
        histogram: histogram(&v, ((v.len() as f64).sqrt().ceil() as usize).clamp(5, 30)),
    }
}

/// Histogram of finite values over their range in `bins` equal bins (the maximum in the last).
pub fn histogram(x: &[f64], bins: usize) -> Histogram {
    let v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() || bins == 0 {
        return Histogram {
            edges: Vec::new(),
            counts: Vec::new(),
        };
    }
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let mut hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi <= lo {
        hi = lo + lo.abs().max(1.0) * 1e-6;
    }
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0u64; bins];
    for x in v {
        counts[(((x - lo) / w) as usize).min(bins - 1)] += 1;
    }
    Histogram {
        edges: (0..=bins).map(|i| lo + w * i as f64).collect(),
        counts,
    }
}

/// A Gumbel distribution F(x) = exp(-exp(-(x - location) / scale)).
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Gumbel {
    pub location: f64,
    pub scale: f64,
}

impl Gumbel {
    /// Fit by moments: scale = sqrt(6) s / pi, location = mean - 0.5772 scale.
    pub fn fit(maxima: &[f64]) -> Self {
        let (mean, sd) = mean_sd(maxima);
        let scale = 6f64.sqrt() * sd / std::f64::consts::PI;
        Self {
            location: mean - 0.577_215_664_9 * scale,
            scale,
        }
    }

    /// The p-quantile, location - scale ln(-ln p).
    pub fn quantile(&self, p: f64) -> f64 {
        self.location - self.scale * (-p.ln()).ln()
    }

    /// The most probable value (the mode): the location.
    pub fn mpm(&self) -> f64 {
        self.location
    }
}

/// 95% percentile-bootstrap interval of `stat` over `x`: `resamples` resamples with replacement,
/// drawn by Philox keyed on `key` (so the same data give the same interval).
pub fn bootstrap_ci95(x: &[f64], stat: impl Fn(&[f64]) -> f64 + Sync, resamples: u32, key: u64) -> [f64; 2] {
    bootstrap_ci95_each(x, |v| [stat(v)], resamples, key)[0]
}

/// [`bootstrap_ci95`] of `K` statistics computed together on each resample (one Gumbel fit for
/// its MPM and its P90): the same resamples, so each interval is the one `bootstrap_ci95` gives
/// for that statistic alone. Resamples run in parallel on the caller's rayon pool; each is
/// drawn from its own index, so the intervals do not depend on the thread count.
pub fn bootstrap_ci95_each<const K: usize>(
    x: &[f64],
    stat: impl Fn(&[f64]) -> [f64; K] + Sync,
    resamples: u32,
    key: u64,
) -> [[f64; 2]; K] {
    use rayon::prelude::*;
    if x.len() < 2 {
        return [[f64::NAN, f64::NAN]; K];
    }
    let n = x.len();
    let values: Vec<[f64; K]> = (0..resamples)
        .into_par_iter()
        .map_init(
            || vec![0.0; n],
            |buf, b| {
                for (i, slot) in buf.iter_mut().enumerate() {
                    let r = crate::rng::draw(key, b, crate::rng::Stream::Bootstrap, i as u32);
                    *slot = x[(crate::rng::uniform_open(r[0]) * n as f64) as usize % n];
                }
                stat(buf)
            },
        )
        .collect();
    std::array::from_fn(|k| {
        let mut stats: Vec<f64> = values.iter().map(|v| v[k]).filter(|v| v.is_finite()).collect();
        stats.sort_by(f64::total_cmp);
        [quantile(&stats, 0.025), quantile(&stats, 0.975)]
    })
}

/// Most probable maximum of a zero-mean narrow-band Gaussian process of standard deviation
/// `sigma` over `cycles` zero up-crossings: sigma sqrt(2 ln N) (Rayleigh peaks; DNV-RP-C205).
pub fn narrow_band_mpm(sigma: f64, cycles: f64) -> f64 {
    if cycles <= 1.0 {
        return f64::NAN;
    }
    sigma * (2.0 * cycles.ln()).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_published_values() {
        // Brown, Cai & DasGupta (2001) style check: 9 of 10 -> (0.596, 0.982).
        let [a, b] = wilson95(9, 10);
        assert!((a - 0.596).abs() < 2e-3 && (b - 0.982).abs() < 2e-3, "{a} {b}");
        let [a, b] = wilson95(0, 20);
        assert_eq!(a, 0.0);
        assert!((b - 0.161).abs() < 2e-3, "{b}");
    }

    /// Gumbel samples by inversion, x = a - b ln(-ln u), u on a fine regular grid of (0, 1)
    /// shuffled by a fixed permutation: the fit recovers a and b.
    fn gumbel_samples(a: f64, b: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let r = crate::rng::draw(7, 0, crate::rng::Stream::Bootstrap, i as u32);
                a - b * (-crate::rng::uniform_open(r[0]).ln()).ln()
            })
            .collect()
    }

    #[test]
    fn gumbel_fit_recovers_its_parameters() {
        let x = gumbel_samples(3.0, 0.5, 20_000);
        let g = Gumbel::fit(&x);
        assert!((g.location - 3.0).abs() < 0.02, "{g:?}");
        assert!((g.scale - 0.5).abs() < 0.02, "{g:?}");
        // The 0.9 quantile is a + 2.2504 b.
        assert!((g.quantile(0.9) - (g.location + 2.2504 * g.scale)).abs() < 1e-3);
    }

    #[test]
    fn quantiles_and_histogram_of_known_data() {
        let x: Vec<f64> = (1..=101).map(f64::from).collect();
        let d = distribution(&x);
        assert_eq!((d.p50, d.p90, d.p99), (51.0, 91.0, 100.0));
        assert_eq!(d.histogram.counts.iter().sum::<u64>(), 101);
        assert_eq!(d.histogram.counts.len(), 11);
        assert_eq!(d.histogram.edges.len(), 12);
        assert_eq!(quantile(&[1.0, 2.0], 0.25), 1.25);
    }

    /// A bootstrap interval of the mean of normal-ish data covers the mean and is about
    /// +-1.96 s / sqrt(n) wide.
    #[test]
    fn bootstrap_interval_of_a_mean_matches_the_normal_theory() {
        let x = gumbel_samples(0.0, 1.0, 400);
        let (m, s) = mean_sd(&x);
        let [lo, hi] = bootstrap_ci95(&x, |v| mean_sd(v).0, 2000, 11);
        let half = 1.96 * s / 20.0;
        assert!(lo < m && m < hi);
        assert!(((hi - lo) / (2.0 * half) - 1.0).abs() < 0.15, "{lo} {hi} vs +-{half}");
        // Reproducible.
        assert_eq!(bootstrap_ci95(&x, |v| mean_sd(v).0, 2000, 11), [lo, hi]);
    }

    /// Statistics bootstrapped together get the intervals each gets alone (the same
    /// resamples), and the intervals are the same bits on one thread as on four.
    #[test]
    fn bootstrapped_together_or_alone_on_any_threads_the_intervals_agree() {
        let x = gumbel_samples(3.0, 0.5, 300);
        let mpm = |v: &[f64]| Gumbel::fit(v).mpm();
        let p90 = |v: &[f64]| Gumbel::fit(v).quantile(0.9);
        let both = |v: &[f64]| [mpm(v), p90(v)];
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| bootstrap_ci95_each(&x, both, 500, 7))
        };
        let together = on(1);
        assert_eq!(together, on(4));
        assert_eq!(together[0], bootstrap_ci95(&x, mpm, 500, 7));
        assert_eq!(together[1], bootstrap_ci95(&x, p90, 500, 7));
        assert!(
            together[0][0] < together[0][1] && together[0][1] < together[1][1],
            "{together:?}"
        );
    }

    /// The largest of N independent Rayleigh peaks (a narrow-band Gaussian process) has its
    /// mode at sigma sqrt(2 ln N): the Gumbel MPM of simulated per-record maxima agrees.
    #[test]
    fn narrow_band_mpm_matches_simulated_rayleigh_maxima() {
        let (sigma, n) = (2.0, 1000usize);
        let maxima: Vec<f64> = (0..2000u32)
            .map(|rec| {
                (0..n as u32)
                    .map(|k| {
                        let r = crate::rng::draw(3, rec, crate::rng::Stream::Bootstrap, k);
                        sigma * (-2.0 * crate::rng::uniform_open(r[0]).ln()).sqrt()
                    })
                    .fold(0.0, f64::max)
            })
            .collect();
        let g = Gumbel::fit(&maxima);
        let nb = narrow_band_mpm(sigma, n as f64);
        assert!((g.mpm() / nb - 1.0).abs() < 0.02, "Gumbel MPM {} vs {nb}", g.mpm());
    }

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
