//! The decision rule (docs/physics.md section 10, "The naming rule and its calibration"): a
//! name when a candidate's fall in the generalised least-squares misfit is beyond what the
//! largest fall of any candidate of its stage reaches on data with no effect, and `unexplained`
//! when the misfit left is beyond what a correct model leaves.
//!
//! The null distributions come from the linear-Gaussian model of the stage: whitened residuals
//! e ~ N(0, I) (the stage's covariance holds the measurement, the one record, the Monte Carlo
//! error and the shared systematic errors) and each candidate's response spanned by its
//! whitened Jacobian at the no-effect value, U_c (orthonormal, rank r_c). A candidate's fall
//! is then |U_c' e|^2 ~ chi-square(r_c) alone, and the family-wise test takes the smallest
//! p-value over the stage's candidates (Westfall & Young 1993, Resampling-Based Multiple
//! Testing, the min-P procedure): its quantile at the stage's alpha, found from `NULL_DRAWS`
//! draws, is the critical p that names. The constants were frozen on 2026-12-24, before the
//! benchmark that judges them (docs/physics.md section 10).

use nalgebra::{DMatrix, DVector};
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// The chance that data with no effect get any name, over the three stages together.
pub const FAMILY_ALPHA: f64 = 0.05;
/// The chance that data with no effect are called `unexplained`, over the three stages.
pub const GAP_ALPHA: f64 = 0.10;
/// Draws of the null distribution of a stage's largest fall.
pub const NULL_DRAWS: usize = 20_000;
/// The power at which the detectability limit is stated.
pub const POWER: f64 = 0.8;
/// The overdispersion is estimated only where the model left by every candidate's direction
/// together misfits beyond this quantile (its own chi-square test), and on at least
/// `MIN_OVERDISPERSION_DOF` degrees of freedom.
pub const OVERDISPERSION_QUANTILE: f64 = 0.95;
pub const MIN_OVERDISPERSION_DOF: usize = 5;
/// QAICc units: the bucket within which two gains keep the library's order (see `order_key`).
pub const TIE_BUCKET: f64 = 0.05;

/// One stage's share of a rate spread over `stages` independent stages (Sidak 1967): the
/// stages judge disjoint items.
pub fn per_stage(total: f64, stages: usize) -> f64 {
    1.0 - (1.0 - total).powf(1.0 / stages.max(1) as f64)
}

/// The upper tail of chi-square(dof) at `q`.
pub fn chi2_sf(q: f64, dof: usize) -> f64 {
    if q <= 0.0 {
        return 1.0;
    }
    ChiSquared::new(dof.max(1) as f64).map_or(f64::NAN, |d| 1.0 - d.cdf(q))
}

/// The chi-square(dof) quantile with upper tail `p`.
pub fn chi2_isf(p: f64, dof: usize) -> f64 {
    ChiSquared::new(dof.max(1) as f64).map_or(f64::INFINITY, |d| d.inverse_cdf(1.0 - p))
}

/// The upper tail at `q` of the noncentral chi-square with `dof` degrees of freedom and
/// noncentrality `lambda`: the Poisson mixture sum_j Pois(j; lambda/2) P(chi2(dof + 2j) > q)
/// (Johnson, Kotz & Balakrishnan 1995, Continuous Univariate Distributions 2, ch. 29).
pub fn ncx2_sf(q: f64, dof: usize, lambda: f64) -> f64 {
    if lambda <= 0.0 {
        return chi2_sf(q, dof);
    }
    let m = lambda / 2.0;
    let (mut sum, mut weight_total) = (0.0, 0.0);
    let mut ln_w = -m;
    for j in 0..2000usize {
        if j > 0 {
            ln_w += m.ln() - (j as f64).ln();
        }
        let w = ln_w.exp();
        sum += w * chi2_sf(q, dof + 2 * j);
        weight_total += w;
        if j as f64 > m && 1.0 - weight_total < 1e-10 {
            break;
        }
    }
    sum
}

/// Whether a stage's misfit `q` on `dof` degrees of freedom is beyond what a correct model
/// leaves at the stage's share of [`GAP_ALPHA`].
pub fn gap_significant(q: f64, dof: usize, stages: usize) -> bool {
    dof > 0 && q > chi2_isf(per_stage(GAP_ALPHA, stages), dof)
}

/// An orthonormal basis of the span of `columns` (whitened responses), keeping the directions
/// whose singular value is at least `tolerance` of the largest.
pub fn span(columns: &[DVector<f64>], tolerance: f64) -> DMatrix<f64> {
    let n = columns.first().map_or(0, |c| c.len());
    if columns.is_empty() {
        return DMatrix::zeros(n, 0);
    }
    let a = DMatrix::from_columns(columns);
    let svd = a.svd(true, false);
    let u = svd.u.expect("asked for U");
    let top = svd.singular_values.iter().copied().fold(0.0, f64::max);
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&i| top > 0.0 && svd.singular_values[i] >= tolerance * top)
        .collect();
    DMatrix::from_fn(n, keep.len(), |i, j| u[(i, keep[j])])
}

/// The stage's null distribution of its smallest chi-square p-value over the candidates'
/// spans `spans` (n x r_c each) when the whitened residuals are N(0, I): `NULL_DRAWS` draws
/// from a generator seeded by `seed` (the same every run), sorted. Empty without a span.
pub fn null_smallest_p(spans: &[DMatrix<f64>], seed: u64) -> Vec<f64> {
    let spans: Vec<&DMatrix<f64>> = spans.iter().filter(|s| s.ncols() > 0).collect();
    let Some(n) = spans.first().map(|s| s.nrows()) else {
        return Vec::new();
    };
    let mut normal = standard_normals(seed);
    let mut smallest: Vec<f64> = (0..NULL_DRAWS)
        .map(|_| {
            let e = DVector::from_fn(n, |_, _| normal());
            spans
                .iter()
                .map(|u| chi2_sf((u.transpose() * &e).norm_squared(), u.ncols()))
                .fold(1.0, f64::min)
        })
        .collect();
    smallest.sort_by(f64::total_cmp);
    smallest
}

/// The critical p of a stage: the `alpha` quantile of its null distribution of the smallest
/// p (`null`, sorted, from [`null_smallest_p`]); `alpha` itself without one.
pub fn critical_p(null: &[f64], alpha: f64) -> f64 {
    if null.is_empty() {
        return alpha;
    }
    let k = ((alpha * null.len() as f64).floor() as usize).clamp(1, null.len()) - 1;
    null[k]
}

/// The family-wise adjusted p of a stage's smallest p `observed` (Westfall & Young 1993): the
/// share of its null draws `null` (sorted) at or below it; uniform on (0, 1) where the
/// linear-Gaussian null holds. 1 without a null.
pub fn adjusted_p(null: &[f64], observed: f64) -> f64 {
    if null.is_empty() {
        return 1.0;
    }
    null.partition_point(|&p| p <= observed) as f64 / null.len() as f64
}

/// The stage's overdispersion c and its degrees of freedom, once, from the global linear model
/// (every candidate's direction together, the columns of `union`): Q_global / nu where that
/// misfit fails its own chi-square test (quantile [`OVERDISPERSION_QUANTILE`]) on at least
/// [`MIN_OVERDISPERSION_DOF`] degrees of freedom; else 1, the stated uncertainties taken as
/// they are (0 degrees of freedom: c not estimated).
pub fn overdispersion(e0: &[f64], union: &DMatrix<f64>) -> (f64, usize) {
    let e = DVector::from_column_slice(e0);
    let basis = span(
        &(0..union.ncols())
            .map(|j| union.column(j).clone_owned())
            .collect::<Vec<_>>(),
        1e-6,
    );
    let left = &e - &basis * (basis.transpose() * &e);
    let dof = e0.len().saturating_sub(basis.ncols());
    let q = left.norm_squared();
    if dof >= MIN_OVERDISPERSION_DOF && q > chi2_isf(1.0 - OVERDISPERSION_QUANTILE, dof) {
        (q / dof as f64, dof)
    } else {
        (1.0, 0)
    }
}

/// The threshold a 95% profile interval's misfit / c rises to: chi-square(1) where c is not
/// estimated, the F(1, dof) quantile where it is (the misfit's scale estimated on dof degrees
/// of freedom; Venzon & Moolgavkar 1988 with an estimated scale).
pub fn profile_rise(c_dof: usize) -> f64 {
    use statrs::distribution::FisherSnedecor;
    if c_dof == 0 {
        return chi2_isf(0.05, 1);
    }
    FisherSnedecor::new(1.0, c_dof as f64).map_or(chi2_isf(0.05, 1), |f| f.inverse_cdf(0.95))
}

/// Gain in (quasi-)AICc of a model with `k1` parameters and misfit `s1` over one with `k0` and
/// `s0`, on `n` items, the misfits divided by the stage's overdispersion `c` (QAICc, Burnham
/// & Anderson 2002, section 6.2): the scale rivals and families are judged on.
pub fn qaicc_gain(s0: f64, k0: usize, s1: f64, k1: usize, n: usize, c: f64) -> f64 {
    let penalty = aicc(0.0, k1, n) - aicc(0.0, k0, n);
    (s0 - s1) / c - penalty
}

pub fn aicc(sum_z2: f64, k: usize, n: usize) -> f64 {
    let (k, n) = (k as f64, n as f64);
    let corr = if n - k - 1.0 > 0.0 {
        2.0 * k * (k + 1.0) / (n - k - 1.0)
    } else {
        1e9
    };
    sum_z2 + 2.0 * k + corr
}

/// The sort key of a candidate with QAICc gain `gain` at library position `order`: gains in
/// the same [`TIE_BUCKET`] keep the library's order (of two effects with the same signature
/// the first listed is named, and the pair flagged confounded). A total order, unlike a
/// tolerance comparison (two gains each within the tolerance of a third need not be).
pub fn order_key(gain: f64, order: usize) -> (i64, usize) {
    let bucket = if gain.is_finite() {
        -(gain / TIE_BUCKET).floor() as i64
    } else {
        i64::MAX
    };
    (bucket, order)
}

/// Standard normals from SplitMix64 and Box-Muller, seeded: the rule's own generator, so its
/// thresholds do not depend on the simulation's streams.
pub fn standard_normals(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    let mut uniform = move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 + 1e-18
    };
    move || {
        let (a, b) = (uniform(), uniform());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The calibrated min-P rule names pure error at its alpha, whatever the candidates'
    /// ranks and however alike their spans (here 7 candidates on 24 items, two of them nearly
    /// parallel, one of rank 2): 20,000 fresh draws judged by the critical p from the rule's
    /// own draws (another seed) give 5.0 +- 0.5%. Bonferroni at the same alpha is conservative
    /// where spans correlate.
    #[test]
    fn the_min_p_rule_holds_its_family_wise_rate() {
        let n = 24;
        let mut normal = standard_normals(3);
        let col = |normal: &mut dyn FnMut() -> f64| DVector::from_fn(n, |_, _| normal());
        let a = col(&mut normal);
        let near = &a + col(&mut normal) * 0.1;
        let mut spans = vec![span(std::slice::from_ref(&a), 1e-6), span(&[near], 1e-6)];
        spans.push(span(&[col(&mut normal), col(&mut normal)], 1e-6));
        for _ in 0..4 {
            spans.push(span(&[col(&mut normal)], 1e-6));
        }
        assert_eq!(spans[2].ncols(), 2);
        let null = null_smallest_p(&spans, 99);
        let p = critical_p(&null, 0.05);
        assert!(p > 0.05 / 7.0 && p < 0.05 / 5.0, "critical p {p}");
        let mut draws = standard_normals(2027);
        let trials = 20_000;
        let smallest: Vec<f64> = (0..trials)
            .map(|_| {
                let e = DVector::from_fn(n, |_, _| draws());
                spans
                    .iter()
                    .map(|u| chi2_sf((u.transpose() * &e).norm_squared(), u.ncols()))
                    .fold(1.0, f64::min)
            })
            .collect();
        let share = |f: &dyn Fn(f64) -> bool| smallest.iter().filter(|&&x| f(x)).count() as f64 / trials as f64;
        let rate = share(&|x| x <= p);
        assert!((rate - 0.05).abs() < 0.005, "{rate}");
        // The adjusted p of fresh null draws is uniform: its deciles hold a tenth each.
        for q in [0.1, 0.5, 0.9] {
            let below = share(&|x| adjusted_p(&null, x) <= q);
            assert!((below - q).abs() < 0.012, "P(adjusted p <= {q}) = {below}");
        }
    }

    /// The noncentral chi-square against its mean and a closed case: one degree of freedom,
    /// P(|Z + mu| > z_0.975) at mu = 1.96 + 0.84 is 0.80.
    #[test]
    fn noncentral_chi_square_power() {
        let q = chi2_isf(0.05, 1);
        let mu: f64 = 1.959_964 + 0.841_621;
        let p = ncx2_sf(q, 1, mu * mu);
        assert!((p - 0.800).abs() < 0.002, "{p}");
        assert!((ncx2_sf(q, 1, 0.0) - 0.05).abs() < 1e-9);
        assert!(ncx2_sf(chi2_isf(0.05, 2), 2, 10.0) < ncx2_sf(q, 1, 10.0));
    }

    #[test]
    fn the_overdispersion_is_estimated_only_where_the_misfit_fails() {
        let n = 30;
        let union = DMatrix::from_fn(n, 2, |i, j| if i % 2 == j { 1.0 } else { 0.0 });
        let small: Vec<f64> = (0..n).map(|i| if i % 3 == 0 { 1.0 } else { -0.5 }).collect();
        assert_eq!(overdispersion(&small, &union), (1.0, 0));
        let big: Vec<f64> = small.iter().map(|x| 4.0 * x).collect();
        let (c, dof) = overdispersion(&big, &union);
        assert_eq!(dof, 28);
        assert!(c > 2.0, "{c}");
        assert!(profile_rise(dof) > profile_rise(0));
    }

    #[test]
    fn the_order_key_is_total_and_keeps_near_ties_in_library_order() {
        let mut v = vec![(4.02, 2usize), (4.01, 0), (4.04, 1), (9.0, 3), (f64::NAN, 4)];
        v.sort_by_key(|&(g, o)| order_key(g, o));
        let order: Vec<usize> = v.iter().map(|x| x.1).collect();
        assert_eq!(order, [3, 0, 1, 2, 4]);
        assert!((per_stage(0.05, 3) - 0.016952).abs() < 1e-5);
    }
}
