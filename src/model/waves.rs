//! Irregular waves: JONSWAP spectrum, random-frequency synthesis, Rayleigh amplitudes, random
//! phases and cos-2s directional spreading (`docs/physics.md` section 2).

use std::cell::RefCell;
use std::collections::VecDeque;
use std::f64::consts::PI;
use std::sync::Arc;

use crate::rng::{draw, uniform_open, Stream};

/// JONSWAP spectrum (DNV-RP-C205 section 3.5.5), renormalised so that 4 sqrt(m0) = Hs exactly
/// (the A_gamma = 1 - 0.287 ln(gamma) factor of the standard is only approximate).
#[derive(Clone, Debug)]
pub struct Jonswap {
    /// Significant wave height Hs (m).
    pub hs: f64,
    /// Peak period Tp (s).
    pub tp: f64,
    /// Peak enhancement factor gamma (-); 1 gives Pierson-Moskowitz.
    pub gamma: f64,
    norm: f64,
}

impl Jonswap {
    pub fn new(hs: f64, tp: f64, gamma: f64) -> Self {
        let mut s = Self {
            hs,
            tp,
            gamma,
            norm: 1.0,
        };
        // m0 of the un-normalised shape by Simpson's rule on [0.2, 12] wp (tails beyond hold
        // less than 1e-6 of the energy); then scale so that m0 = Hs^2 / 16.
        let wp = s.peak_omega();
        let (a, b, n) = (0.2 * wp, 12.0 * wp, 20_000);
        let h = (b - a) / n as f64;
        let mut m0 = s.density(a) + s.density(b);
        for i in 1..n {
            m0 += s.density(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        m0 *= h / 3.0;
        s.norm = hs * hs / 16.0 / m0;
        s
    }

    /// Peak frequency wp = 2 pi / Tp (rad/s).
    pub fn peak_omega(&self) -> f64 {
        2.0 * PI / self.tp
    }

    /// The mean square 2 S(w_i) dw_i of each component of a grid (m^2): a component's
    /// amplitude is its square root times a unit Rayleigh draw (docs/physics.md section 2).
    pub fn mean_squares(&self, freqs: &FrequencyGrid) -> Vec<f64> {
        (0..freqs.len())
            .map(|i| 2.0 * self.density(freqs.omega(i)) * freqs.bin_width)
            .collect()
    }

    /// Spectral density S(w) (m^2 s / rad).
    pub fn density(&self, w: f64) -> f64 {
        if w <= 0.0 {
            return 0.0;
        }
        let wp = self.peak_omega();
        let sigma = if w <= wp { 0.07 } else { 0.09 };
        let pm = 5.0 / 16.0 * self.hs * self.hs * wp.powi(4) * w.powi(-5) * (-1.25 * (w / wp).powi(-4)).exp();
        let a_gamma = 1.0 - 0.287 * self.gamma.ln();
        let r = (-0.5 * ((w - wp) / (sigma * wp)).powi(2)).exp();
        self.norm * a_gamma * pm * self.gamma.powf(r)
    }
}

/// The frequencies of a record: components on the record's own grid w_k = k dw,
/// dw = 2 pi / (N dt), N = `n_fft` >= the steps of the record (a power of two), so the record is
/// exactly periodic in N dt and its signals are one inverse FFT each (docs/physics.md section 2).
/// Every grid frequency in the band is a component, unless a cap is set: then the band is split
/// into blocks of m grid bins and one bin per block is kept, drawn from the campaign seed, with
/// the block's width m dw (the old "one random frequency per bin" sea, on the grid).
#[derive(Clone, Debug, PartialEq)]
pub struct FrequencyGrid {
    pub n_fft: usize,
    /// Grid spacing dw = 2 pi / (N dt) (rad/s).
    pub d_omega: f64,
    /// FFT bin k of each component (0 < k < N / 2), ascending.
    pub bins: Vec<usize>,
    /// Spectral width each component stands for (rad/s): dw, or m dw when capped.
    pub bin_width: f64,
}

/// Which random offsets a capped grid uses (independent streams for waves and gusts).
#[derive(Clone, Copy, Debug)]
pub enum GridUse {
    Waves = 0,
    Gust = 1,
}

/// FFT length for a record of `steps` steps: the next power of two (at least 2).
pub fn fft_len(steps: u64) -> usize {
    (steps as usize).next_power_of_two().max(2)
}

impl FrequencyGrid {
    /// Components between `omega_lo` and `omega_hi` (rad/s) for a record of `steps` steps of
    /// `dt` (s). Frequencies at or above Nyquist (pi / dt) are dropped.
    pub fn new(
        omega_lo: f64,
        omega_hi: f64,
        dt: f64,
        steps: u64,
        cap: Option<usize>,
        campaign_seed: u64,
        using: GridUse,
    ) -> Self {
        let n_fft = fft_len(steps);
        let d_omega = 2.0 * PI / (n_fft as f64 * dt);
        let k_lo = ((omega_lo / d_omega).ceil() as usize).max(1);
        let k_hi = ((omega_hi / d_omega).floor() as usize).min(n_fft / 2 - 1);
        if k_hi < k_lo {
            return Self {
                n_fft,
                d_omega,
                bins: Vec::new(),
                bin_width: d_omega,
            };
        }
        let count = k_hi - k_lo + 1;
        match cap {
            Some(c) if c > 0 && c < count => {
                let m = count.div_ceil(c);
                let blocks = count / m;
                let bins = (0..blocks)
                    .map(|j| {
                        let index = (using as u32) << 24 | j as u32;
                        let u = uniform_open(draw(campaign_seed, 0, Stream::Frequencies, index)[0]);
                        k_lo + j * m + ((u * m as f64) as usize).min(m - 1)
                    })
                    .collect();
                Self {
                    n_fft,
                    d_omega,
                    bins,
                    bin_width: m as f64 * d_omega,
                }
            }
            _ => Self {
                n_fft,
                d_omega,
                bins: (k_lo..=k_hi).collect(),
                bin_width: d_omega,
            },
        }
    }

    /// Frequency of component i (rad/s).
    pub fn omega(&self, i: usize) -> f64 {
        self.bins[i] as f64 * self.d_omega
    }

    pub fn len(&self) -> usize {
        self.bins.len()
    }

    pub fn is_empty(&self) -> bool {
        self.bins.is_empty()
    }
}

/// cos-2s directional spreading D(th) = G(s+1) / (2 sqrt(pi) G(s+1/2)) cos^2s((th - th_p) / 2)
/// (docs/physics.md section 2), sampled by inverting its tabulated distribution function.
#[derive(Clone, Debug)]
pub struct Spreading {
    /// Spreading exponent s (-); larger is narrower.
    pub s: f64,
    cdf: Vec<f64>,
}

const SPREAD_TABLE: usize = 2048;

impl Spreading {
    pub fn new(s: f64) -> Self {
        let mut cdf = Vec::with_capacity(SPREAD_TABLE + 1);
        let mut acc = 0.0;
        cdf.push(0.0);
        for k in 0..SPREAD_TABLE {
            let th = -PI + (k as f64 + 0.5) * 2.0 * PI / SPREAD_TABLE as f64;
            acc += (th / 2.0).cos().powf(2.0 * s);
            cdf.push(acc);
        }
        for c in cdf.iter_mut() {
            *c /= acc;
        }
        Self { s, cdf }
    }

    /// Direction offset (rad, in [-pi, pi]) for a uniform u in (0, 1).
    pub fn sample(&self, u: f64) -> f64 {
        let k = self.cdf.partition_point(|&c| c < u).clamp(1, SPREAD_TABLE);
        let (c0, c1) = (self.cdf[k - 1], self.cdf[k]);
        let f = if c1 > c0 { (u - c0) / (c1 - c0) } else { 0.5 };
        -PI + (k as f64 - 1.0 + f) * 2.0 * PI / SPREAD_TABLE as f64
    }
}

/// A seed's sea and each component's complex amplitude a_i e^{i eps_i} = [a cos eps, a sin eps]
/// (m), shared between the cases that draw it ([`SeaRealisation::drawn`]).
#[derive(Clone, Debug)]
pub struct DrawnSea {
    pub sea: Arc<SeaRealisation>,
    pub phasor: Arc<Vec<[f64; 2]>>,
}

/// Draws a thread remembers: two blocks of 8 seeds, which the CPU backend runs through every
/// case of a sea before the next block (about 0.25 MB a seed of a 3-hour record).
const KEEP_SEAS: usize = 16;

thread_local! {
    static SEAS: RefCell<VecDeque<(u128, DrawnSea)>> = const { RefCell::new(VecDeque::new()) };
}

/// One realisation's sea: per component amplitude, phase and direction.
#[derive(Clone, Debug)]
pub struct SeaRealisation {
    /// Amplitudes a_i (m): Rayleigh with mean square 2 S(w_i) dw.
    pub amplitude: Vec<f64>,
    /// Phases eps_i (rad) in [0, 2 pi).
    pub phase: Vec<f64>,
    /// Coming-from directions theta_i (rad, body axes).
    pub direction: Vec<f64>,
}

impl SeaRealisation {
    /// Draw the sea of wave seed `wave_seed`: amplitude a_i = sqrt(2 S dw) sqrt(-ln u1) (a
    /// Rayleigh variable, E[a^2] = 2 S dw), eps_i = 2 pi u2, direction = mean + spread(u3).
    pub fn draw(
        spectrum: &Jonswap,
        freqs: &FrequencyGrid,
        mean_direction: f64,
        spreading: Option<&Spreading>,
        campaign_seed: u64,
        wave_seed: u32,
    ) -> Self {
        let mean_squares = spectrum.mean_squares(freqs);
        Self::draw_from(
            &mean_squares,
            freqs,
            mean_direction,
            spreading,
            campaign_seed,
            wave_seed,
        )
    }

    /// [`SeaRealisation::draw`] from the spectrum's mean squares on the grid
    /// ([`Jonswap::mean_squares`], the same for every seed of a case).
    pub fn draw_from(
        mean_squares: &[f64],
        freqs: &FrequencyGrid,
        mean_direction: f64,
        spreading: Option<&Spreading>,
        campaign_seed: u64,
        wave_seed: u32,
    ) -> Self {
        let n = freqs.len();
        let mut out = Self {
            amplitude: Vec::with_capacity(n),
            phase: Vec::with_capacity(n),
            direction: Vec::with_capacity(n),
        };
        for i in 0..n {
            let r = draw(campaign_seed, wave_seed, Stream::WaveComponents, i as u32);
            out.amplitude.push((mean_squares[i] * -uniform_open(r[0]).ln()).sqrt());
            out.phase.push(2.0 * PI * uniform_open(r[1]));
            out.direction
                .push(mean_direction + spreading.map_or(0.0, |s| s.sample(uniform_open(r[2]))));
        }
        out
    }

    /// [`SeaRealisation::draw_from`] and each component's complex amplitude a e^{i eps} (m),
    /// remembered by this thread for its last [`KEEP_SEAS`] draws under a 128-bit hash of every
    /// argument. The draw is a pure function of them, so a case that shares another's sea (another
    /// method, wind or gain set, run after it on the CPU) gets the same bits without the
    /// logarithm, sine and cosine of every component again.
    pub fn drawn(
        mean_squares: &[f64],
        freqs: &FrequencyGrid,
        mean_direction: f64,
        spreading: Option<&Spreading>,
        campaign_seed: u64,
        wave_seed: u32,
    ) -> DrawnSea {
        // The key: every argument (the grid by its component count, all the draw reads of it).
        let mut h = xxhash_rust::xxh3::Xxh3::new();
        h.update(&(freqs.len() as u64).to_le_bytes());
        h.update(bytemuck::cast_slice(mean_squares));
        h.update(&mean_direction.to_bits().to_le_bytes());
        match spreading {
            Some(sp) => {
                h.update(&[1]);
                h.update(&sp.s.to_bits().to_le_bytes());
                h.update(bytemuck::cast_slice(&sp.cdf));
            }
            None => h.update(&[0]),
        }
        h.update(&campaign_seed.to_le_bytes());
        h.update(&wave_seed.to_le_bytes());
        let key = h.digest128();
        let known = SEAS.with(|m| m.borrow().iter().find(|(k, _)| *k == key).map(|(_, d)| d.clone()));
        if let Some(d) = known {
            return d;
        }
        let sea = Self::draw_from(mean_squares, freqs, mean_direction, spreading, campaign_seed, wave_seed);
        let phasor = sea
            .amplitude
            .iter()
            .zip(&sea.phase)
            .map(|(a, p)| {
                let (sn, cs) = p.sin_cos();
                [a * cs, a * sn]
            })
            .collect();
        let d = DrawnSea {
            sea: Arc::new(sea),
            phasor: Arc::new(phasor),
        };
        SEAS.with(|m| {
            let mut m = m.borrow_mut();
            if m.len() == KEEP_SEAS {
                m.pop_front();
            }
            m.push_back((key, d.clone()));
        });
        d
    }

    /// Zeroth moment of the realised sea, sum a_i^2 / 2 (m^2).
    pub fn m0(&self) -> f64 {
        self.amplitude.iter().map(|a| a * a / 2.0).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jonswap_integrates_to_hs_and_peaks_at_tp() {
        let s = Jonswap::new(3.66, 9.7, 3.3);
        let wp = s.peak_omega();
        // Independent trapezoid integral on a fine grid.
        let (a, b, n) = (0.1 * wp, 15.0 * wp, 200_000);
        let h = (b - a) / n as f64;
        let m0: f64 = (0..=n)
            .map(|i| {
                let w = a + i as f64 * h;
                s.density(w) * if i == 0 || i == n { 0.5 } else { 1.0 }
            })
            .sum::<f64>()
            * h;
        assert!((4.0 * m0.sqrt() / 3.66 - 1.0).abs() < 0.01);
        let peak = (1..4000)
            .map(|i| 0.5 * wp + i as f64 * 1e-3 * wp)
            .max_by(|x, y| s.density(*x).total_cmp(&s.density(*y)))
            .unwrap();
        assert!((peak / wp - 1.0).abs() < 2e-3, "peak at {peak}, wp {wp}");
    }

    /// A remembered draw is the fresh draw to the bit (its phasors are a cos eps, a sin eps), a
    /// second call with the same arguments returns the same buffers, and any other seed,
    /// direction or spreading is drawn anew.
    #[test]
    fn a_remembered_sea_is_the_draw_of_its_arguments() {
        let grid = FrequencyGrid::new(0.3, 2.5, 0.3, 4000, None, 5, GridUse::Waves);
        let ms = Jonswap::new(3.0, 9.0, 3.3).mean_squares(&grid);
        let spread = Spreading::new(4.0);
        let d = SeaRealisation::drawn(&ms, &grid, 0.2, Some(&spread), 5, 3);
        let fresh = SeaRealisation::draw_from(&ms, &grid, 0.2, Some(&spread), 5, 3);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&d.sea.amplitude), bits(&fresh.amplitude));
        assert_eq!(bits(&d.sea.phase), bits(&fresh.phase));
        assert_eq!(bits(&d.sea.direction), bits(&fresh.direction));
        for ((p, a), e) in d.phasor.iter().zip(&fresh.amplitude).zip(&fresh.phase) {
            assert_eq!(p[0].to_bits(), (a * e.cos()).to_bits());
            assert_eq!(p[1].to_bits(), (a * e.sin()).to_bits());
        }
        let again = SeaRealisation::drawn(&ms, &grid, 0.2, Some(&spread), 5, 3);
        assert!(Arc::ptr_eq(&d.sea, &again.sea) && Arc::ptr_eq(&d.phasor, &again.phasor));
        let other_seed = SeaRealisation::drawn(&ms, &grid, 0.2, Some(&spread), 5, 4);
        let other_dir = SeaRealisation::drawn(&ms, &grid, 0.3, Some(&spread), 5, 3);
        let other_spread = SeaRealisation::drawn(&ms, &grid, 0.2, Some(&Spreading::new(8.0)), 5, 3);
        let long_crested = SeaRealisation::drawn(&ms, &grid, 0.2, None, 5, 3);
        for o in [&other_seed, &other_dir, &other_spread, &long_crested] {
            assert!(!Arc::ptr_eq(&d.sea, &o.sea));
        }
        assert_ne!(bits(&other_seed.sea.phase), bits(&d.sea.phase));
        assert_ne!(bits(&other_dir.sea.direction), bits(&d.sea.direction));
    }

    #[test]
    fn spreading_samples_match_cos2s_moments() {
        let sp = Spreading::new(4.0);
        let n = 20_000;
        let (mut m, mut m2) = (0.0, 0.0);
        for i in 0..n {
            let th = sp.sample(uniform_open(draw(1, 0, Stream::WaveComponents, i)[2]));
            m += th;
            m2 += th * th;
        }
        m /= n as f64;
        m2 /= n as f64;
        // Independent second moment of cos^2s(th/2) by direct quadrature.
        let k = 100_000;
        let (mut num, mut den) = (0.0, 0.0);
        for j in 0..k {
            let th = -PI + (j as f64 + 0.5) * 2.0 * PI / k as f64;
            let d = (th / 2.0).cos().powf(8.0);
            num += th * th * d;
            den += d;
        }
        assert!(m.abs() < 0.02, "mean {m}");
        assert!((m2 / (num / den) - 1.0).abs() < 0.03, "{m2} vs {}", num / den);
    }
}
