//! The wave and gust signals of a whole record, by inverse FFT (docs/physics.md section 2).
//!
//! Components sit on the record's grid w_k = 2 pi k / (N dt), so every harmonic sum
//! z(t_n) = sum_k c_k e^{i w_k t_n} is the unnormalised inverse DFT of the coefficients placed at
//! bins k. Six complex transforms give the eight signals of every step: the elevation sum S_0 and
//! the three Newman drift sums S_X, S_Y, S_N (complex: the drift is Re[S_j conj(S_0)]), and four
//! real signals packed two to a transform by Hermitian symmetry (Re sum A e^{iwt} is the
//! transform of A/2 at k and conj(A)/2 at N - k): WF surge + i WF sway, WF yaw + i gust speed.

use std::cell::RefCell;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};

/// Index of each signal in a step's row of [`Rows`].
pub mod signal {
    /// Slowly varying drift X, Y, N (N, N, N m), body axes: 3 entries.
    pub const DRIFT: usize = 0;
    /// Wave-frequency motion of the measurement point x, y (m), psi (rad): 3 entries.
    pub const MOTION: usize = 3;
    /// Wave elevation at the WAMIT origin (m).
    pub const ELEVATION: usize = 6;
    /// Gust speed added to the mean wind (m/s).
    pub const GUST: usize = 7;
}
pub const SIGNALS: usize = 8;

/// Values read from the first cache-line (64-byte) boundary of an ordinary allocation, so that
/// a buffer's 32- and 64-byte accesses never straddle two lines: glibc puts a large allocation
/// 16 bytes past a line (on line-aligned buffers the FFT took 18% fewer profile samples), and
/// an over-aligned element type would make it `memalign` each buffer, whose heap fragments
/// raised a run's peak RSS by 60-100 MB (BENCHMARKS.md).
#[derive(Debug, Default)]
struct OnLine<T> {
    values: Vec<T>,
    start: usize,
}

impl<T: Copy> OnLine<T> {
    /// Empty, with room for `n` values from a line boundary (from the allocation's start where
    /// no whole number of values reaches one).
    fn reset(&mut self, n: usize, pad: T) {
        let size = std::mem::size_of::<T>();
        self.values.clear();
        self.values.reserve(n + 64 / size);
        let past = self.values.as_ptr() as usize % 64;
        self.start = if past % size == 0 { (64 - past) % 64 / size } else { 0 };
        self.values.resize(self.start, pad);
    }

    fn as_slice(&self) -> &[T] {
        &self.values[self.start..]
    }
}

/// A record's signals, one `[f64; SIGNALS]` row (64 bytes) per step, each row on one cache
/// line ([`OnLine`]).
#[derive(Debug, Default)]
pub struct Rows(OnLine<f64>);

impl Rows {
    /// Empty, with room for `steps` rows.
    fn reset(&mut self, steps: usize) {
        self.0.reset(SIGNALS * steps, 0.0);
    }

    fn push(&mut self, row: [f64; SIGNALS]) {
        self.0.values.extend_from_slice(&row);
    }
}

impl std::ops::Deref for Rows {
    type Target = [[f64; SIGNALS]];
    fn deref(&self) -> &[[f64; SIGNALS]] {
        bytemuck::cast_slice(self.0.as_slice())
    }
}

impl PartialEq for Rows {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

/// Complex coefficients of one realisation's components on an FFT grid of `n_fft` bins: per
/// component its bin and K complex coefficients.
#[derive(Clone, Debug, Default)]
pub struct Harmonics<const K: usize> {
    pub n_fft: usize,
    pub bins: Vec<usize>,
    /// Frequencies (rad/s), bins x dw.
    pub omega: Vec<f64>,
    pub coefs: Vec<[[f64; 2]; K]>,
}

fn plan(n: usize) -> Arc<dyn Fft<f64>> {
    static PLANNER: OnceLock<Mutex<FftPlanner<f64>>> = OnceLock::new();
    PLANNER
        .get_or_init(|| Mutex::new(FftPlanner::new()))
        .lock()
        .expect("FFT planner lock")
        .plan_fft_inverse(n)
}

/// One thread's buffers, reused from realisation to realisation (a fresh 6 MB of spectra and
/// 2 MB of signals each time cost page faults and the kernel's zeroing, ~8% of a DP run): the
/// six spectra, the FFT's scratch, and signal tables handed back by [`recycle`].
#[derive(Default)]
struct Workspace {
    spectra: [Spectrum; 6],
    scratch: Spectrum,
    tables: Vec<Rows>,
}

/// A spectrum or the FFT's scratch: complex values from a cache line ([`OnLine`]).
type Spectrum = OnLine<Complex64>;

impl Spectrum {
    /// `n` zeros.
    fn zeroed(&mut self, n: usize) {
        let zero = Complex64::new(0.0, 0.0);
        self.reset(n, zero);
        self.values.resize(self.start + n, zero);
    }

    fn as_mut_slice(&mut self) -> &mut [Complex64] {
        &mut self.values[self.start..]
    }
}

thread_local! {
    static WORKSPACE: RefCell<Workspace> = RefCell::new(Workspace::default());
}

/// Signal tables a thread keeps for reuse: the lanes engine's eight records and one more.
const KEEP_TABLES: usize = 9;

/// Give a signal table of [`synthesise`] back to this thread for the next realisation.
pub fn recycle(table: Rows) {
    WORKSPACE.with(|w| {
        let mut w = w.borrow_mut();
        if w.tables.len() < KEEP_TABLES {
            w.tables.push(table);
        }
    });
}

/// A record's signals ([`Rows`]), shared where realisations have the same.
pub type Table = Arc<Rows>;

/// The most bytes of signal tables a diagnosis keeps for sharing (2 MB is a 3-hour model-scale
/// record).
pub const SHARED_BYTES: usize = 512 << 20;

/// Signal tables kept while some caller shares them ([`share_signals`]): a diagnosis simulates
/// the same seas (same seed and wave coefficients) under every candidate that leaves the waves
/// alone (wind, current, damping, thrusters, control), so their transforms are done once.
/// Keyed by the content of the inputs (a 128-bit hash of every coefficient's bits, the grid and
/// the length), a table is only found again for bit-identical inputs: results do not depend on
/// it. The least recently used tables go first past the cap ([`share_signals_within`]).
#[derive(Default)]
struct Shared {
    users: usize,
    /// The byte caps of the live users; the largest is kept.
    caps: Vec<usize>,
    bytes: usize,
    tables: HashMap<u128, Table>,
    order: VecDeque<u128>,
    /// Tables being transformed now, by the thread that first asked: another thread that asks
    /// for the same inputs waits for it instead of transforming them again.
    making: HashMap<u128, Arc<OnceLock<Table>>>,
}

fn shared() -> &'static Mutex<Shared> {
    static SHARED: OnceLock<Mutex<Shared>> = OnceLock::new();
    SHARED.get_or_init(Default::default)
}

/// While one of these lives, [`signals_of`] shares signal tables between realisations with the
/// same inputs; when the last is dropped the tables are freed.
pub struct ShareSignals(usize);

/// Start sharing signal tables (see [`ShareSignals`]), up to [`SHARED_BYTES`].
pub fn share_signals() -> ShareSignals {
    share_signals_within(SHARED_BYTES)
}

/// Start sharing signal tables, keeping at most `bytes` of them (while several sharers live,
/// the largest cap holds).
pub fn share_signals_within(bytes: usize) -> ShareSignals {
    let mut s = shared().lock().expect("signal tables lock");
    s.users += 1;
    s.caps.push(bytes);
    ShareSignals(bytes)
}

impl Drop for ShareSignals {
    fn drop(&mut self) {
        let mut s = shared().lock().expect("signal tables lock");
        s.users -= 1;
        if let Some(at) = s.caps.iter().position(|&c| c == self.0) {
            s.caps.swap_remove(at);
        }
        if s.users == 0 {
            *s = Shared::default();
        }
    }
}

/// The content key of a record's inputs: the 128-bit XXH3 digest of the FFT length, the steps
/// and every bin and coefficient's bytes (a 3-hour model-scale record's coefficients are about
/// 1 MB; XXH3 reads them in a few per cent of the realisation's time where SipHash took 10%).
fn key(n_fft: usize, steps: usize, waves: Option<&Harmonics<7>>, gust: Option<&Harmonics<1>>) -> u128 {
    let mut h = xxhash_rust::xxh3::Xxh3::new();
    h.update(bytemuck::cast_slice(&[n_fft, steps]));
    let present = [waves.is_some() as usize, gust.is_some() as usize];
    h.update(bytemuck::cast_slice(&present));
    feed(&mut h, waves);
    feed(&mut h, gust);
    h.digest128()
}

/// One set of harmonics into a key: its length, bins and coefficient bytes.
fn feed<const K: usize>(h: &mut xxhash_rust::xxh3::Xxh3, harmonics: Option<&Harmonics<K>>) {
    if let Some(m) = harmonics {
        h.update(bytemuck::cast_slice(&[m.bins.len()]));
        h.update(bytemuck::cast_slice(&m.bins));
        h.update(bytemuck::cast_slice(&m.coefs));
    }
}

/// Signal tables made and found again while shared, since the process started.
static SHARED_MADE: AtomicU64 = AtomicU64::new(0);
static SHARED_REUSED: AtomicU64 = AtomicU64::new(0);

/// How many signal tables were transformed and how many found in the shared tables while some
/// [`ShareSignals`] lived, over the whole process (what a run's sharing saved).
pub fn shared_counts() -> (u64, u64) {
    (
        SHARED_MADE.load(Ordering::Relaxed),
        SHARED_REUSED.load(Ordering::Relaxed),
    )
}

/// The signals of a record ([`synthesise`]), from the shared tables while a [`ShareSignals`]
/// lives and the same inputs were seen before.
pub fn signals_of(n_fft: usize, steps: usize, waves: Option<&Harmonics<7>>, gust: Option<&Harmonics<1>>) -> Table {
    if shared().lock().expect("signal tables lock").users == 0 {
        return Arc::new(synthesise(n_fft, steps, waves, gust));
    }
    let k = key(n_fft, steps, waves, gust);
    let cell = {
        let mut s = shared().lock().expect("signal tables lock");
        if let Some(t) = s.tables.get(&k).cloned() {
            // Least recently used goes first: the seas every candidate reuses stay, the one-off
            // seas of candidates that change the waves pass through.
            if let Some(at) = s.order.iter().position(|o| *o == k) {
                s.order.remove(at);
            }
            s.order.push_back(k);
            SHARED_REUSED.fetch_add(1, Ordering::Relaxed);
            return t;
        }
        s.making.entry(k).or_default().clone()
    };
    // The first thread here transforms (outside the lock); one that asks meanwhile waits.
    let mut made = false;
    let table = cell
        .get_or_init(|| {
            made = true;
            Arc::new(synthesise(n_fft, steps, waves, gust))
        })
        .clone();
    if !made {
        SHARED_REUSED.fetch_add(1, Ordering::Relaxed);
        return table;
    }
    SHARED_MADE.fetch_add(1, Ordering::Relaxed);
    let mut s = shared().lock().expect("signal tables lock");
    s.making.remove(&k);
    let bytes = table.len() * std::mem::size_of::<[f64; SIGNALS]>();
    let cap = s.caps.iter().copied().max().unwrap_or(0);
    if s.users > 0 && bytes <= cap && !s.tables.contains_key(&k) {
        while s.bytes + bytes > cap {
            let Some(old) = s.order.pop_front() else { break };
            if let Some(t) = s.tables.remove(&old) {
                s.bytes -= t.len() * std::mem::size_of::<[f64; SIGNALS]>();
            }
        }
        s.bytes += bytes;
        s.order.push_back(k);
        s.tables.insert(k, table.clone());
    }
    table
}

fn c(v: [f64; 2]) -> Complex64 {
    Complex64::new(v[0], v[1])
}

/// The signals of `steps` steps (steps <= n_fft) from the wave coefficients (7 per component:
/// elevation, drift X, Y, N, WF motion x, y, psi) and the gust coefficients (1 per component).
pub fn synthesise(n_fft: usize, steps: usize, waves: Option<&Harmonics<7>>, gust: Option<&Harmonics<1>>) -> Rows {
    assert!(
        steps <= n_fft,
        "a record of {steps} steps needs an FFT of at least that length"
    );
    WORKSPACE.with(|w| {
        let w = &mut *w.borrow_mut();
        let mut table = w.tables.pop().unwrap_or_default();
        table.reset(steps);
        fill(&mut w.spectra, &mut w.scratch, n_fft, waves, gust);
        for row in signals(&w.spectra, steps) {
            table.push(row);
        }
        table
    })
}

/// The six inverse transforms of the coefficients into `spectra` (each `n_fft` long; a
/// transform whose coefficients are all absent is left zero).
fn fill(
    spectra: &mut [Spectrum; 6],
    scratch: &mut Spectrum,
    n_fft: usize,
    waves: Option<&Harmonics<7>>,
    gust: Option<&Harmonics<1>>,
) {
    let i = Complex64::new(0.0, 1.0);
    let mut s = spectra.each_mut().map(|buf| {
        buf.zeroed(n_fft);
        buf.as_mut_slice()
    });
    if let Some(h) = waves {
        assert_eq!(h.n_fft, n_fft);
        for (&k, cf) in h.bins.iter().zip(&h.coefs) {
            for j in 0..4 {
                s[j][k] += c(cf[j]);
            }
            let (a, b, p) = (c(cf[4]), c(cf[5]), c(cf[6]));
            s[4][k] += 0.5 * (a + i * b);
            s[4][n_fft - k] += 0.5 * (a.conj() + i * b.conj());
            s[5][k] += 0.5 * p;
            s[5][n_fft - k] += 0.5 * p.conj();
        }
    }
    if let Some(h) = gust {
        assert_eq!(h.n_fft, n_fft);
        for (&k, cf) in h.bins.iter().zip(&h.coefs) {
            let g = c(cf[0]);
            s[5][k] += 0.5 * i * g;
            s[5][n_fft - k] += 0.5 * i * g.conj();
        }
    }
    let fft = plan(n_fft);
    scratch.zeroed(fft.get_inplace_scratch_len());
    let scratch = scratch.as_mut_slice();
    let active = [
        waves.is_some(),
        waves.is_some(),
        waves.is_some(),
        waves.is_some(),
        waves.is_some(),
        waves.is_some() || gust.is_some(),
    ];
    for (buf, on) in s.iter_mut().zip(active) {
        if on {
            fft.process_with_scratch(buf, scratch);
        }
    }
}

/// Each step's signals from the transforms `s`: the Newman drift products, the WF motions, the
/// elevation and the gust.
fn signals(spectra: &[Spectrum; 6], steps: usize) -> impl Iterator<Item = [f64; SIGNALS]> + '_ {
    let s = spectra.each_ref().map(Spectrum::as_slice);
    (0..steps).map(move |n| {
        let s0 = s[0][n];
        let newman = |z: Complex64| z.re * s0.re + z.im * s0.im;
        [
            newman(s[1][n]),
            newman(s[2][n]),
            newman(s[3][n]),
            s[4][n].re,
            s[4][n].im,
            s[5][n].re,
            s0.re,
            s[5][n].im,
        ]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tables of several lengths, fresh and recycled, start on a cache line and hold the rows
    /// pushed; the spectra and scratch do too.
    #[test]
    fn rows_and_spectra_start_on_a_cache_line() {
        for (k, steps) in [1usize, 7, 1000, 34_152, 50, 34_153].into_iter().enumerate() {
            let mut rows = Rows::default();
            for round in 0..2 {
                rows.reset(steps);
                for n in 0..steps {
                    rows.push([(n + k + round) as f64; SIGNALS]);
                }
                assert_eq!(rows.as_ptr() as usize % 64, 0, "{steps} steps, round {round}");
                assert_eq!(rows.len(), steps);
                assert!(rows
                    .iter()
                    .enumerate()
                    .all(|(n, r)| r[SIGNALS - 1] == (n + k + round) as f64));
            }
            let mut a = Spectrum::default();
            a.zeroed(steps);
            assert_eq!(a.as_slice().as_ptr() as usize % 64, 0);
            assert!(a.as_slice().len() == steps && a.as_slice().iter().all(|c| c.re == 0.0 && c.im == 0.0));
        }
    }
}
