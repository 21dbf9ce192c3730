//! DP wave filter: a Kalman filter on a low-frequency model plus a wave-frequency oscillator per
//! axis (paper sections 4.5.2-4.5.3, Eqs 12-17; Fossen 1994). Per axis (surge x, sway y, yaw psi,
//! earth frame), states [xi, eta_H, eta_L, nu_L, b]:
//!   xi' = eta_H,  eta_H' = -w0^2 xi - 2 eps w0 eta_H + w_H      (HF oscillator, Eqs 15-16)
//!   eta_L' = nu_L, nu_L' = (tau + b) / M + w_L                    (LF model with D ~ 0, Eq 13)
//!   b' = w_b                                                      (slowly varying bias force)
//!   y = eta_H + eta_L + v
//! The bias state is Fossen's (1994, 2021 section 13.3) standard addition: without it a steady
//! environmental load makes the LF estimate lag the true position in proportion to the load. It
//! stays inside the observer: the controller receives no integral effect from it (paper section
//! 4.5.2), so mean loads still give offsets F / P.
//! discretised exactly at the control period, with the stationary Kalman gain (solved once by
//! iterating the discrete Riccati equation). Only the LF estimate feeds the controller.

use nalgebra::{Complex, SMatrix};
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

type M5 = SMatrix<f64, 5, 5>;
type V5 = SMatrix<f64, 5, 1>;

/// Tuning of one axis (SI at the campaign scale; yaw in rad).
#[derive(Clone, Copy, Debug, Default)]
pub struct AxisTuning {
    /// LF model mass M (kg, or kg m^2 for yaw): rigid body plus added mass.
    pub mass: f64,
    /// HF oscillator frequency w0 (rad/s), near the wave peak frequency.
    pub hf_omega: f64,
    /// HF relative damping eps (-): 0.1 irregular, 0.01 regular seas (paper 4.5.3).
    pub hf_damping: f64,
    /// Intensity of the LF acceleration noise w_L (m s^-1.5).
    pub lf_noise: f64,
    /// Intensity of the HF noise w_H (m s^-1.5).
    pub hf_noise: f64,
    /// Standard deviation of the position measurement v (m).
    pub measurement_noise: f64,
    /// Intensity of the bias-force noise w_b (N s^-0.5), relative to M: w_b / M (m s^-2.5).
    pub bias_noise: f64,
    /// Whether the filter has the bias state at all (off: b stays zero and does not act).
    pub bias: bool,
}

/// Discrete model and stationary gain of one axis.
#[derive(Clone, Copy, Debug)]
pub struct AxisFilter {
    phi: [[f64; 5]; 5],
    gamma: [f64; 5],
    gain: [f64; 5],
}

/// Number of observer states per axis.
pub const STATES: usize = 5;

/// A process-wide cache keyed by the bit patterns of a tuning and step.
type Memo<V> = OnceLock<Mutex<HashMap<[u64; 9], V>>>;

fn memo<V: Copy>(cache: &'static Memo<V>, key: [u64; 9], compute: impl FnOnce() -> V) -> V {
    let cache = cache.get_or_init(Default::default);
    if let Some(v) = cache.lock().expect("observer cache").get(&key) {
        return *v;
    }
    let v = compute();
    cache.lock().expect("observer cache").insert(key, v);
    v
}

fn tuning_key(t: &AxisTuning, dt: f64) -> [u64; 9] {
    [
        t.mass,
        t.hf_omega,
        t.hf_damping,
        t.lf_noise,
        t.hf_noise,
        t.measurement_noise,
        if t.bias { t.bias_noise } else { f64::NAN },
        dt,
        0.0,
    ]
    .map(f64::to_bits)
}

fn expm(a: SMatrix<f64, 6, 6>) -> SMatrix<f64, 6, 6> {
    // Scaling and squaring with a 20-term Taylor series (||A dt|| is small for DP steps).
    let norm = a.abs().max();
    let squarings = (norm.max(1e-30).log2().ceil().max(0.0) as u32) + 4;
    let a = a / 2f64.powi(squarings as i32);
    let mut term = SMatrix::<f64, 6, 6>::identity();
    let mut sum = term;
    for k in 1..20 {
        term = term * a / k as f64;
        sum += term;
    }
    for _ in 0..squarings {
        sum = sum * sum;
    }
    sum
}

impl AxisFilter {
    /// The filter of a tuning and step, computed once and then taken from a process-wide cache
    /// (the Riccati iteration costs more than many steps; every realisation of a case shares it).
    pub fn cached(t: &AxisTuning, dt: f64) -> Self {
        static CACHE: Memo<AxisFilter> = OnceLock::new();
        memo(&CACHE, tuning_key(t, dt), || Self::new(t, dt))
    }

    pub fn new(t: &AxisTuning, dt: f64) -> Self {
        let (w0, eps) = (t.hf_omega, t.hf_damping);
        // Augmented [A B; 0 0] gives Phi and the zero-order-hold input vector together.
        let mut aug = SMatrix::<f64, 6, 6>::zeros();
        aug[(0, 1)] = 1.0;
        aug[(1, 0)] = -w0 * w0;
        aug[(1, 1)] = -2.0 * eps * w0;
        aug[(2, 3)] = 1.0;
        aug[(3, 4)] = if t.bias { 1.0 / t.mass } else { 0.0 };
        aug[(3, 5)] = 1.0 / t.mass;
        let e = expm(aug * dt);
        let phi: M5 = e.fixed_view::<5, 5>(0, 0).into();
        let gamma: V5 = e.fixed_view::<5, 1>(0, 5).into();
        // Process noise enters eta_H', nu_L' and b'; Q_d ~ G Qc G^T dt.
        let mut q = M5::zeros();
        q[(1, 1)] = t.hf_noise * t.hf_noise * dt;
        q[(3, 3)] = t.lf_noise * t.lf_noise * dt;
        q[(4, 4)] = if t.bias {
            (t.bias_noise * t.mass).powi(2) * dt
        } else {
            0.0
        };
        let r = t.measurement_noise * t.measurement_noise;
        let h = nalgebra::RowVector5::new(0.0, 1.0, 1.0, 0.0, 0.0);
        let mut gain = stationary_gain(&phi, &q, r, &h);
        if !t.bias {
            gain[4] = 0.0;
        }
        let m = |i: usize, j: usize| phi[(i, j)];
        Self {
            phi: std::array::from_fn(|i| std::array::from_fn(|j| m(i, j))),
            gamma: std::array::from_fn(|i| gamma[i]),
            gain: std::array::from_fn(|i| gain[i]),
        }
    }

    /// Frequency response of the stationary filter from the measured position to its LF position
    /// and LF velocity estimates (after the update), at `w` rad/s, for a filter stepped every
    /// `dt` s with no input: the complex gains (eta_L / y, nu_L / (i w y)), so 1 is a perfect
    /// estimate of a slow motion and 0 a perfect rejection. From x+_{k+1} = (I - K H) Phi x+_k
    /// + K y_{k+1}: X(z) = z (z I - (I - K H) Phi)^-1 K Y(z), z = exp(i w dt).
    pub fn lf_response(&self, w: f64, dt: f64) -> (Complex<f64>, Complex<f64>) {
        let phi = M5::from_fn(|i, j| self.phi[i][j]);
        let k = V5::from_fn(|i, _| self.gain[i]);
        let h = nalgebra::RowVector5::new(0.0, 1.0, 1.0, 0.0, 0.0);
        let a = (M5::identity() - k * h) * phi;
        let z = Complex::from_polar(1.0, w * dt);
        let m = SMatrix::<Complex<f64>, 5, 5>::identity() * z - a.map(Complex::from);
        // A filter with a pole on the unit circle (degenerate inputs) passes everything: NaN.
        let Some(inv) = m.try_inverse() else {
            return (Complex::new(f64::NAN, 0.0), Complex::new(f64::NAN, 0.0));
        };
        let x = inv * k.map(Complex::from) * z;
        (x[2], x[3] / Complex::new(0.0, w))
    }

    /// Transition matrix, input vector and stationary gain (the GPU's copy of the filter).
    pub fn matrices(&self) -> ([[f64; 5]; 5], [f64; 5], [f64; 5]) {
        (self.phi, self.gamma, self.gain)
    }
}

/// Stationary Kalman gain K = P H^T / (H P H^T + r) of the predicted covariance P, the
/// stabilising solution of the filter Riccati equation P = Phi P Phi^T - Phi P H^T (H P H^T +
/// r)^-1 H P Phi^T + Q, by the structured doubling algorithm (Chu, Fan & Lin 2005, Numerical
/// Algorithms 39): quadratic convergence in a few dozen doublings where the plain Riccati
/// recursion needs tens of thousands of steps for slow LF poles.
fn stationary_gain(phi: &M5, q: &M5, r: f64, h: &nalgebra::RowVector5<f64>) -> V5 {
    doubling_gain(phi, q, r, h).unwrap_or_else(|| recursion_gain(phi, q, r, h))
}

fn doubling_gain(phi: &M5, q: &M5, r: f64, h: &nalgebra::RowVector5<f64>) -> Option<V5> {
    let id = M5::identity();
    let (mut a, mut g, mut p) = (phi.transpose(), h.transpose() * h / r, *q);
    for _ in 0..64 {
        let w = (id + g * p).try_inverse()?;
        let a_next = a * w * a;
        let g_next = g + a * w * g * a.transpose();
        let p_next = p + a.transpose() * p * w * a;
        let change = (p_next - p).abs().max() / p_next.abs().max().max(1e-300);
        (a, g, p) = (a_next, g_next, p_next);
        if change < 1e-15 {
            break;
        }
    }
    let s = (h * p * h.transpose())[(0, 0)] + r;
    let k = p * h.transpose() / s;
    k.iter().all(|v| v.is_finite()).then_some(k)
}

/// The plain Riccati recursion from P = r I, to convergence (the fallback where doubling meets a
/// singular or non-finite step, as extreme inputs can give).
fn recursion_gain(phi: &M5, q: &M5, r: f64, h: &nalgebra::RowVector5<f64>) -> V5 {
    let mut p = M5::identity() * r.max(1e-12);
    let mut gain = V5::zeros();
    for _ in 0..200_000 {
        let s = (h * p * h.transpose())[(0, 0)] + r;
        let k = p * h.transpose() / s;
        let p_next = phi * (M5::identity() - k * h) * p * phi.transpose() + q;
        let change = (k - gain).abs().max();
        gain = k;
        p = p_next;
        if !(change >= 1e-14) {
            break;
        }
    }
    gain
}

/// The wave-filtering design rule for the LF noise intensity (`docs/physics.md` section 6): the
/// largest w_L for which the LF position estimate passes at most `leakage` (amplitude ratio, e.g.
/// 0.1) of measured motion at the HF oscillator frequency w0. A wider LF band makes the LF
/// velocity estimate lag less at the controller's natural frequency, so the D action is kept
/// (Fossen 2021, section 13.3: the observer's LF bandwidth well above the controller's); the
/// leakage bound keeps the wave filtering. Bisection in log w_L (the leakage rises with w_L), the
/// other intensities as given. Returns w_L in `t.lf_noise`'s units.
pub fn lf_noise_for_wave_leakage(t: &AxisTuning, dt: f64, leakage: f64) -> f64 {
    static CACHE: Memo<f64> = OnceLock::new();
    let mut key = tuning_key(&AxisTuning { lf_noise: 0.0, ..*t }, dt);
    key[8] = leakage.to_bits();
    memo(&CACHE, key, || bisect_wave_leakage(t, dt, leakage))
}

fn bisect_wave_leakage(t: &AxisTuning, dt: f64, leakage: f64) -> f64 {
    let leak = |lf_noise: f64| {
        let f = AxisFilter::new(&AxisTuning { lf_noise, ..*t }, dt);
        f.lf_response(t.hf_omega, dt).0.norm()
    };
    let (mut lo, mut hi) = ((t.hf_noise * 1e-6).ln(), (t.hf_noise * 1e2).ln());
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if !(leak(mid.exp()) <= leakage) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo.exp()
}

/// What a tuning does at step `dt`, as `dpmc check` reports it: the share of measured motion at
/// the wave peak w0 the LF position estimate passes (-), and the phase lag (deg) of the LF
/// velocity estimate at the controller's natural frequency sqrt(P / M) for P gain `p`.
pub fn filter_quality(t: &AxisTuning, dt: f64, p: f64) -> (f64, f64) {
    let f = AxisFilter::cached(t, dt);
    let leakage = f.lf_response(t.hf_omega, dt).0.norm();
    let w_c = (p / t.mass).sqrt();
    (leakage, -f.lf_response(w_c, dt).1.arg().to_degrees())
}

/// Filter state of one axis.
#[derive(Clone, Copy, Debug, Default)]
pub struct AxisState {
    pub x: [f64; 5],
}

impl AxisState {
    /// Measurement update with innovation `y - y_hat` computed by the caller (so yaw can wrap).
    pub fn predicted_measurement(&self) -> f64 {
        self.x[1] + self.x[2]
    }

    /// Start at rest at `eta_l` with the bias already holding `bias` (N).
    pub fn at_equilibrium(eta_l: f64, bias: f64) -> Self {
        Self {
            x: [0.0, 0.0, eta_l, 0.0, bias],
        }
    }

    pub fn update(&mut self, f: &AxisFilter, innovation: f64) {
        for i in 0..STATES {
            self.x[i] += f.gain[i] * innovation;
        }
    }

    /// Time update with input force `tau` (earth frame) held over the step.
    pub fn predict(&mut self, f: &AxisFilter, tau: f64) {
        let x = self.x;
        for i in 0..STATES {
            self.x[i] = f.phi[i].iter().zip(&x).map(|(a, b)| a * b).sum::<f64>() + f.gamma[i] * tau;
        }
    }

    pub fn lf_position(&self) -> f64 {
        self.x[2]
    }

    pub fn lf_velocity(&self) -> f64 {
        self.x[3]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn tuning() -> AxisTuning {
        // Drillship surge at model scale: M ~ 1,570 kg, waves near 4.1 rad/s.
        AxisTuning {
            mass: 1570.0,
            hf_omega: 4.1,
            hf_damping: 0.1,
            lf_noise: 0.002,
            hf_noise: 0.3,
            measurement_noise: 0.005,
            bias_noise: 1e-4,
            bias: true,
        }
    }

    /// Response of the LF estimate to a pure sinusoid of frequency w in the measurement, after
    /// the transient: the amplitude ratio |eta_L| / |y|.
    fn lf_gain_at(w: f64) -> f64 {
        lf_gain_of(&tuning(), w)
    }

    fn lf_gain_of(t: &AxisTuning, w: f64) -> f64 {
        let dt = 0.05;
        let f = AxisFilter::new(t, dt);
        let mut s = AxisState::default();
        let mut peak: f64 = 0.0;
        let n = 20_000;
        for k in 0..n {
            let y = (w * k as f64 * dt).sin();
            let innov = y - s.predicted_measurement();
            s.update(&f, innov);
            if k > n / 2 {
                peak = peak.max(s.lf_position().abs());
            }
            s.predict(&f, 0.0);
        }
        peak
    }

    /// The measure: wave-frequency motion at the peak frequency passes into the LF estimate at
    /// under 10% of its amplitude, while slow motion (a 60 s period) passes at over 90%.
    #[test]
    fn lf_estimate_rejects_wave_frequency_motion() {
        let wf = lf_gain_at(4.1);
        let lf = lf_gain_at(2.0 * PI / 60.0);
        assert!(wf < 0.10, "wave-frequency leakage {wf}");
        assert!(lf > 0.90, "low-frequency tracking {lf}");
    }

    /// The closed-form frequency response agrees with stepping the filter through a sinusoid.
    #[test]
    fn frequency_response_matches_time_stepping() {
        let f = AxisFilter::new(&tuning(), 0.05);
        for w in [4.1, 2.0 * PI / 60.0, 0.5] {
            let closed = f.lf_response(w, 0.05).0.norm();
            let stepped = lf_gain_at(w);
            assert!(
                (closed - stepped).abs() < 0.01 * stepped.max(0.01),
                "w {w}: {closed} vs {stepped}"
            );
        }
    }

    /// The design rule puts the wave-frequency leakage at its bound (checked by stepping the
    /// filter), and the wider LF band it gives makes the velocity estimate lag less at the DP
    /// controller's natural frequency (about 0.26 rad/s in sway at 1:40) than a tenfold narrower
    /// tuning does.
    #[test]
    fn wave_leakage_rule_keeps_the_filtering_and_cuts_the_velocity_lag() {
        let t = AxisTuning {
            lf_noise: lf_noise_for_wave_leakage(&tuning(), 0.05, 0.1),
            ..tuning()
        };
        let leak = lf_gain_of(&t, 4.1);
        assert!((leak - 0.1).abs() < 0.005, "leakage {leak}");
        assert!(lf_gain_of(&t, 2.0 * PI / 60.0) > 0.9);
        let narrow = AxisTuning {
            lf_noise: t.lf_noise / 10.0,
            ..t
        };
        let lag = |t: &AxisTuning| -AxisFilter::new(t, 0.05).lf_response(0.26, 0.05).1.arg().to_degrees();
        let (wide, narrow) = (lag(&t), lag(&narrow));
        assert!(
            wide > 0.0 && wide < 15.0 && narrow > 1.5 * wide,
            "velocity lag {wide} vs {narrow} deg"
        );
    }

    /// The doubling solution of the Riccati equation is the fixed point of the plain Kalman
    /// recursion, run to convergence from P = R I.
    #[test]
    fn doubling_gain_is_the_recursions_fixed_point() {
        for lf_noise in [0.002, 0.2] {
            let t = AxisTuning { lf_noise, ..tuning() };
            let dt = 0.05;
            let f = AxisFilter::new(&t, dt);
            let (phi, _, _) = f.matrices();
            let phi = M5::from_fn(|i, j| phi[i][j]);
            let mut q = M5::zeros();
            q[(1, 1)] = t.hf_noise.powi(2) * dt;
            q[(3, 3)] = t.lf_noise.powi(2) * dt;
            q[(4, 4)] = (t.bias_noise * t.mass).powi(2) * dt;
            let r = t.measurement_noise.powi(2);
            let h = nalgebra::RowVector5::new(0.0, 1.0, 1.0, 0.0, 0.0);
            let mut p = M5::identity() * r;
            let mut k = V5::zeros();
            for _ in 0..400_000 {
                let s = (h * p * h.transpose())[(0, 0)] + r;
                k = p * h.transpose() / s;
                p = phi * (M5::identity() - k * h) * p * phi.transpose() + q;
            }
            for i in 0..STATES {
                let scale = k[i].abs().max(1e-9);
                assert!(
                    (f.gain[i] - k[i]).abs() < 1e-6 * scale,
                    "lf {lf_noise} state {i}: {} vs {}",
                    f.gain[i],
                    k[i]
                );
            }
        }
    }
}
