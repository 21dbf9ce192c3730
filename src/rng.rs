//! Counter-based random numbers: Philox4x32-10 (Salmon et al., "Parallel random numbers: as easy
//! as 1, 2, 3", SC'11).
//!
//! Every random number in dpmc is a pure function of (campaign seed, wave-seed number, stream,
//! index), so a realisation's numbers never depend on thread count, batch, shard or backend.
//! The WGSL mirror is `shaders/philox.wgsl`; uniforms are built from 24 bits so that the same
//! `u32` gives the same value in f32 (GPU) and f64 (CPU).

const M0: u32 = 0xD251_1F53;
const M1: u32 = 0xCD9E_8D57;
const W0: u32 = 0x9E37_79B9;
const W1: u32 = 0xBB67_AE85;

/// What a block of random numbers is used for: the `stream` word of the Philox counter.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// Frequency jitter inside each spectral bin (shared by a whole campaign).
    Frequencies = 1,
    /// Per-component Rayleigh amplitude, phase and spreading direction of one sea.
    WaveComponents = 2,
    /// Per-component amplitude and phase of the wind gust record.
    Gust = 3,
    /// Measurement noise added to twin data.
    MeasurementNoise = 4,
    /// Resampling indices of bootstrap intervals.
    Bootstrap = 5,
    /// Latin-hypercube points of a gain sweep.
    Sweep = 6,
    /// Draws of the diagnosis recovery benchmark (hidden effects, sizes, seed offsets).
    Benchmark = 7,
    /// The time of a thruster failure during the record (capability transients).
    Failure = 8,
    /// Latin-hypercube draws of calibrated effect parameters (`run --calibration`).
    Calibration = 9,
}

#[inline]
fn mulhilo(a: u32, b: u32) -> (u32, u32) {
    let p = (a as u64) * (b as u64);
    ((p >> 32) as u32, p as u32)
}

/// Philox4x32 with 10 rounds: 4 words of counter, 2 words of key, 4 random words out.
pub fn philox4x32_10(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = counter;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k[0] = k[0].wrapping_add(W0);
            k[1] = k[1].wrapping_add(W1);
        }
        let (hi0, lo0) = mulhilo(M0, c[0]);
        let (hi1, lo1) = mulhilo(M1, c[2]);
        c = [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0];
    }
    c
}

/// The random words for (campaign seed, wave seed, stream, index).
pub fn draw(campaign_seed: u64, wave_seed: u32, stream: Stream, index: u32) -> [u32; 4] {
    philox4x32_10(
        [index, stream as u32, wave_seed, 0],
        [campaign_seed as u32, (campaign_seed >> 32) as u32],
    )
}

/// Uniform on (0, 1) from the top 24 bits, never 0 or 1 (safe for `ln`). Exact in f32.
#[inline]
pub fn uniform_open(x: u32) -> f64 {
    ((x >> 8) as f64 + 0.5) * (1.0 / 16_777_216.0)
}

/// `points` points of a Latin hypercube in the unit cube of `dims` dimensions (McKay, Beckman &
/// Conover 1979): each dimension's range cut in `points` strata, each stratum used once (a
/// Fisher-Yates permutation per dimension), a uniform point inside each; keyed to `(seed,
/// stream)`, dimension `j` as the wave-seed word.
pub fn latin_hypercube(points: usize, dims: usize, seed: u64, stream: Stream) -> Vec<Vec<f64>> {
    let n = points;
    let cols: Vec<Vec<f64>> = (0..dims)
        .map(|j| {
            let mut perm: Vec<usize> = (0..n).collect();
            for i in (1..n).rev() {
                let r = draw(seed, j as u32, stream, i as u32);
                let k = (uniform_open(r[0]) * (i + 1) as f64) as usize % (i + 1);
                perm.swap(i, k);
            }
            (0..n)
                .map(|i| {
                    let r = draw(seed, j as u32, stream, (n + i) as u32);
                    (perm[i] as f64 + uniform_open(r[1])) / n as f64
                })
                .collect()
        })
        .collect();
    (0..n).map(|i| (0..dims).map(|j| cols[j][i]).collect()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Known-answer test from the Random123 distribution (kat_vectors, philox4x32_10).
    #[test]
    fn philox_known_answers() {
        assert_eq!(
            philox4x32_10([0, 0, 0, 0], [0, 0]),
            [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]
        );
        assert_eq!(
            philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]
        );
        assert_eq!(
            philox4x32_10(
                [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
                [0xa4093822, 0x299f31d0]
            ),
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
        );
    }

    #[test]
    fn uniforms_are_uniform() {
        let n = 20_000u32;
        let mut sum = 0.0;
        let mut sum2 = 0.0;
        for i in 0..n {
            let u = uniform_open(draw(7, 3, Stream::WaveComponents, i)[1]);
            assert!(u > 0.0 && u < 1.0);
            sum += u;
            sum2 += u * u;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        // Mean of U(0,1) is 1/2 with standard error 1/sqrt(12 n) = 0.002: 5 sigma band.
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.004, "var {var}");
    }
}
