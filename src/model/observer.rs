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

use nalgebra::SMatrix;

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
        use std::collections::HashMap;
        use std::sync::{Mutex, OnceLock};
        static CACHE: OnceLock<Mutex<HashMap<[u64; 8], AxisFilter>>> = OnceLock::new();
        let key = [
            t.mass,
            t.hf_omega,
            t.hf_damping,
            t.lf_noise,
            t.hf_noise,
            t.measurement_noise,
            if t.bias { t.bias_noise } else { f64::NAN },
            dt,
        ]
        .map(f64::to_bits);
        let cache = CACHE.get_or_init(Default::default);
        if let Some(f) = cache.lock().expect("filter cache").get(&key) {
            return *f;
        }
        let f = Self::new(t, dt);
        cache.lock().expect("filter cache").insert(key, f);
        f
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
        let mut p = M5::identity() * r.max(1e-12);
        let mut gain = V5::zeros();
        for _ in 0..200_000 {
            // Predicted covariance P-, gain, then the next prediction.
            let s = (h * p * h.transpose())[(0, 0)] + r;
            let k = p * h.transpose() / s;
            let p_post = (M5::identity() - k * h) * p;
            let p_next = phi * p_post * phi.transpose() + q;
            let change = (k - gain).abs().max();
            gain = k;
            p = p_next;
            if change < 1e-14 {
                break;
            }
        }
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

    /// Transition matrix, input vector and stationary gain (the GPU's copy of the filter).
    pub fn matrices(&self) -> ([[f64; 5]; 5], [f64; 5], [f64; 5]) {
        (self.phi, self.gamma, self.gain)
    }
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
        let dt = 0.05;
        let f = AxisFilter::new(&tuning(), dt);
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
}
