//! Harmonic sums over many components, advanced step by step with exact phases.
//!
//! The phase of component i after k steps is defined exactly as the 64-bit integer
//! `inc_i * k mod 2^64`, angle = phase * 2 pi / 2^64 (docs/physics.md section 9), so a 3-hour record
//! has no phase drift and the GPU, which keeps the same integer, sees the same angle. On the CPU
//! the phasor e^{i w t} is advanced by one complex multiplication per step and re-seeded from the
//! exact phase every `RESYNC` steps, which keeps it within ~1e-13 of the exact value while using no
//! trigonometry on the hot path.

use std::f64::consts::PI;

const RESYNC: u64 = 256;
/// Components per vector group; banks are padded with zero-coefficient components to a multiple.
const LANES: usize = 4;
const TWO_POW_64: f64 = 18_446_744_073_709_551_616.0;

/// The phase increment per step of a component of frequency `omega` (rad/s) with step `dt` (s).
pub fn phase_increment(omega: f64, dt: f64) -> u64 {
    let cycles = (omega * dt / (2.0 * PI)).rem_euclid(1.0);
    (cycles * TWO_POW_64) as u64
}

/// Angle (rad, in [0, 2 pi)) of an integer phase.
pub fn phase_angle(phase: u64) -> f64 {
    phase as f64 * (2.0 * PI / TWO_POW_64)
}

/// A bank of N components and K complex coefficient vectors c_k; each step gives
/// S_k(t) = sum_i c_{k,i} e^{i w_i t}.
#[derive(Clone, Debug)]
pub struct PhasorBank<const K: usize> {
    inc: Vec<u64>,
    w_re: Vec<f64>,
    w_im: Vec<f64>,
    rot_re: Vec<f64>,
    rot_im: Vec<f64>,
    /// coef_re[k][i], coef_im[k][i].
    coef_re: [Vec<f64>; K],
    coef_im: [Vec<f64>; K],
    step: u64,
}

impl<const K: usize> PhasorBank<K> {
    /// `coefs[i][k]` is the complex coefficient of output k for component i.
    pub fn new(omega: &[f64], dt: f64, coefs: &[[[f64; 2]; K]]) -> Self {
        let pad = omega.len().next_multiple_of(LANES) - omega.len();
        let omega: Vec<f64> = omega.iter().copied().chain(std::iter::repeat_n(0.0, pad)).collect();
        let coefs: Vec<[[f64; 2]; K]> = coefs
            .iter()
            .copied()
            .chain(std::iter::repeat_n([[0.0; 2]; K], pad))
            .collect();
        let inc: Vec<u64> = omega.iter().map(|&w| phase_increment(w, dt)).collect();
        let rot: Vec<(f64, f64)> = inc.iter().map(|&p| phase_angle(p).sin_cos()).collect();
        let n = omega.len();
        let mut bank = Self {
            w_re: vec![1.0; n],
            w_im: vec![0.0; n],
            rot_re: rot.iter().map(|r| r.1).collect(),
            rot_im: rot.iter().map(|r| r.0).collect(),
            coef_re: std::array::from_fn(|k| coefs.iter().map(|c| c[k][0]).collect()),
            coef_im: std::array::from_fn(|k| coefs.iter().map(|c| c[k][1]).collect()),
            inc,
            step: 0,
        };
        bank.resync();
        bank
    }

    fn resync(&mut self) {
        for i in 0..self.inc.len() {
            let (s, c) = phase_angle(self.inc[i].wrapping_mul(self.step)).sin_cos();
            self.w_re[i] = c;
            self.w_im[i] = s;
        }
    }

    /// The K sums at the current step, then advance one step.
    ///
    /// Components are processed in groups of `LANES` with one partial sum per lane, added in a
    /// fixed order at the end: the compiler can vectorise this without reassociating floating
    /// point, so the result is the same on every machine and thread count.
    #[inline]
    pub fn sums_and_advance(&mut self) -> [[f64; 2]; K] {
        let n = self.w_re.len();
        let groups = n / LANES;
        let mut acc_re = [[0.0f64; LANES]; K];
        let mut acc_im = [[0.0f64; LANES]; K];
        for g in 0..groups {
            let base = g * LANES;
            let wr: &mut [f64; LANES] = (&mut self.w_re[base..base + LANES]).try_into().unwrap();
            let wi: &mut [f64; LANES] = (&mut self.w_im[base..base + LANES]).try_into().unwrap();
            let rr: &[f64; LANES] = self.rot_re[base..base + LANES].try_into().unwrap();
            let ri: &[f64; LANES] = self.rot_im[base..base + LANES].try_into().unwrap();
            for k in 0..K {
                let cr: &[f64; LANES] = self.coef_re[k][base..base + LANES].try_into().unwrap();
                let ci: &[f64; LANES] = self.coef_im[k][base..base + LANES].try_into().unwrap();
                for l in 0..LANES {
                    acc_re[k][l] += cr[l] * wr[l] - ci[l] * wi[l];
                    acc_im[k][l] += cr[l] * wi[l] + ci[l] * wr[l];
                }
            }
            for l in 0..LANES {
                let (a, b) = (wr[l], wi[l]);
                wr[l] = a * rr[l] - b * ri[l];
                wi[l] = a * ri[l] + b * rr[l];
            }
        }
        self.step += 1;
        if self.step % RESYNC == 0 {
            self.resync();
        }
        std::array::from_fn(|k| {
            let mut s = [0.0; 2];
            for l in 0..LANES {
                s[0] += acc_re[k][l];
                s[1] += acc_im[k][l];
            }
            s
        })
    }

    /// The same sums as [`Self::sums_and_advance`] by direct trigonometry, then advance.
    pub fn sums_exact_and_advance(&mut self) -> [[f64; 2]; K] {
        let s = self.sums_exact(self.step);
        self.step += 1;
        s
    }

    /// Reference evaluation with one sin/cos per component (the benchmark's baseline, and the
    /// test oracle): the sums at step `step`, without changing the bank.
    pub fn sums_exact(&self, step: u64) -> [[f64; 2]; K] {
        let mut out = [[0.0; 2]; K];
        for i in 0..self.inc.len() {
            let (b, a) = phase_angle(self.inc[i].wrapping_mul(step)).sin_cos();
            for k in 0..K {
                let (cr, ci) = (self.coef_re[k][i], self.coef_im[k][i]);
                out[k][0] += cr * a - ci * b;
                out[k][1] += cr * b + ci * a;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recurrence_matches_exact_phase_over_a_long_record() {
        let omega: Vec<f64> = (0..50).map(|i| 0.3 + 0.037 * i as f64).collect();
        let coefs: Vec<[[f64; 2]; 1]> = (0..50).map(|i| [[1.0 / (1.0 + i as f64), 0.3]]).collect();
        let mut bank = PhasorBank::<1>::new(&omega, 0.316, &coefs);
        let mut worst: f64 = 0.0;
        for step in 0..40_000u64 {
            let s = bank.sums_and_advance();
            if step % 997 == 0 {
                let e = bank.sums_exact(step);
                worst = worst.max((s[0][0] - e[0][0]).abs()).max((s[0][1] - e[0][1]).abs());
            }
        }
        assert!(worst < 1e-10, "phasor drift {worst}");
        // And the exact phase is the continuous one: w t mod 2 pi at t = 40,000 dt.
        let t = 40_000.0 * 0.316;
        let exact = (omega[7] * t).rem_euclid(2.0 * PI);
        let ours = phase_angle(phase_increment(omega[7], 0.316).wrapping_mul(40_000));
        assert!((exact - ours).abs() < 1e-7, "{exact} vs {ours}");
    }
}
