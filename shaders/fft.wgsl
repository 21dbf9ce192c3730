// The wave and gust signals of whole records on the GPU: the WGSL mirror of
// src/model/synthesis.rs (see it and docs/physics.md section 2). Per realisation, six complex
// spectra of n_fft bins are filled from the components (scatter_waves, then scatter_gust), turned
// into time series by an inverse four-step FFT (Bailey 1990: n_fft = n1 n2, n1 and n2 at most
// TILE; two dispatches, each transform of length n1 or n2 done in workgroup memory; a radix-2
// Stockham FFT, one dispatch per stage, for grids above TILE^2; ping-pong between two buffers,
// twiddles from a table computed in f64 on the host), and combined into the eight
// signals of every step that the time-loop kernel (sim.wgsl) reads:
//   series[2 (r T + n)]     = drift X, Y, N, elevation
//   series[2 (r T + n) + 1] = WF motion x, y, psi, gust speed
// Spectra: [(r * 6 + signal) * n_fft + bin]; signals S_0, S_X, S_Y, S_N, (x + i y), (psi + i gust).
// The layout mirrors src/backend/gpu/fft.rs (checked by a naga test).

struct FftParams {
    n_fft: u32,
    log2n: u32,
    stage: u32,
    n_realisations: u32,
    total_steps: u32,
    n_wave: u32,        // wave components per realisation (padded to the batch's largest)
    n_gust: u32,        // gust components per realisation (padded)
    log2n1: u32,        // four-step: n1 = 2^log2n1, n2 = n_fft / n1
}

@group(0) @binding(0) var<uniform> p: FftParams;
// Per realisation and component: complex amplitude a e^{i eps} (waves) or the gust's.
@group(0) @binding(1) var<storage, read> wave_amp: array<vec2<f32>>;
// Per factor set and component, complex: [Tx, Ty], [Tn, Hx], [Hy, Hpsi] (drift coefficients and
// measurement-point RAOs). A long-crested case shares one set; a spread realisation has its own.
@group(0) @binding(2) var<storage, read> wave_factors: array<vec4<f32>>;
// Per case slot and component: FFT bin.
@group(0) @binding(3) var<storage, read> wave_bins: array<u32>;
@group(0) @binding(4) var<storage, read> gust_amp: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read> gust_bins: array<u32>;
// Per realisation: case slot, factor set, wave components, gust components.
@group(0) @binding(6) var<storage, read> realisation_info: array<vec4<u32>>;
@group(0) @binding(7) var<storage, read_write> src: array<vec2<f32>>;
@group(0) @binding(8) var<storage, read_write> dst: array<vec2<f32>>;
@group(0) @binding(9) var<storage, read_write> series: array<vec4<f32>>;
// e^{2 pi i t / n_fft} for t < n_fft / 2.
@group(0) @binding(10) var<storage, read> twiddle: array<vec2<f32>>;

fn linear_id(wid: vec3<u32>, nwg: vec3<u32>, lid: vec3<u32>) -> u32 {
    return (wid.y * nwg.x + wid.x) * 64u + lid.x;
}

fn cmul(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x);
}

fn conj(a: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x, -a.y);
}

// i z.
fn times_i(a: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(-a.y, a.x);
}

@compute @workgroup_size(64)
fn scatter_waves(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let id = linear_id(wid, nwg, lid);
    let r = id / max(p.n_wave, 1u);
    let i = id % max(p.n_wave, 1u);
    if (r >= p.n_realisations) {
        return;
    }
    let m = realisation_info[r];
    if (i >= m.z) {
        return;
    }
    let n = p.n_fft;
    let k = wave_bins[m.x * p.n_wave + i];
    let a = wave_amp[r * p.n_wave + i];
    let fb = (m.y * p.n_wave + i) * 3u;
    let f0 = wave_factors[fb];
    let f1 = wave_factors[fb + 1u];
    let f2 = wave_factors[fb + 2u];
    let base = r * 6u * n;
    src[base + k] = a;
    src[base + n + k] = cmul(a, f0.xy);
    src[base + 2u * n + k] = cmul(a, f0.zw);
    src[base + 3u * n + k] = cmul(a, f1.xy);
    let ax = cmul(a, f1.zw);
    let ay = cmul(a, f2.xy);
    let ap = cmul(a, f2.zw);
    // Re sum A e^{iwt}: A / 2 at k and conj(A) / 2 at n - k; two real signals share a transform.
    src[base + 4u * n + k] = 0.5 * (ax + times_i(ay));
    src[base + 4u * n + n - k] = 0.5 * (conj(ax) + times_i(conj(ay)));
    src[base + 5u * n + k] = 0.5 * ap;
    src[base + 5u * n + n - k] = 0.5 * conj(ap);
}

@compute @workgroup_size(64)
fn scatter_gust(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let id = linear_id(wid, nwg, lid);
    let r = id / max(p.n_gust, 1u);
    let i = id % max(p.n_gust, 1u);
    if (r >= p.n_realisations) {
        return;
    }
    let m = realisation_info[r];
    if (i >= m.w) {
        return;
    }
    let n = p.n_fft;
    let k = gust_bins[m.x * p.n_gust + i];
    let g = gust_amp[r * p.n_gust + i];
    let at = r * 6u * n + 5u * n;
    src[at + k] = src[at + k] + 0.5 * times_i(g);
    src[at + n - k] = src[at + n - k] + 0.5 * times_i(conj(g));
}

// One radix-2 Stockham stage of the unnormalised inverse transform, src -> dst.
@compute @workgroup_size(64)
fn stockham(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let id = linear_id(wid, nwg, lid);
    let half = p.n_fft / 2u;
    if (id >= p.n_realisations * 6u * half) {
        return;
    }
    let base = (id / half) * p.n_fft;
    let j = id % half;
    let ns = 1u << p.stage;
    let k = j & (ns - 1u);
    let a = src[base + j];
    let b = cmul(twiddle[k * (p.n_fft >> (p.stage + 1u))], src[base + j + half]);
    let o = base + ((j - k) << 1u) + k;
    dst[o] = a + b;
    dst[o + ns] = a - b;
}

// The longest transform done in workgroup memory (8 KB of vec2<f32>). A workgroup transforms
// TILE / m adjacent columns (or rows) of length m at once, so that its loads and stores touch
// adjacent addresses (coalesced) whatever the stride of one column.
const TILE: u32 = 1024u;
const FFT_WG: u32 = 256u;
var<workgroup> tile: array<vec2<f32>, 1024>;

// e^{2 pi i t / n_fft} for t < n_fft (the table holds the first half; the second is its negative).
fn twiddle_at(t: u32) -> vec2<f32> {
    let h = p.n_fft / 2u;
    if (t < h) {
        return twiddle[t];
    }
    return -twiddle[t - h];
}

// j with its low `bits` bits reversed (j < 2^bits).
fn reversed(j: u32, bits: u32) -> u32 {
    return select(reverseBits(j) >> (32u - bits), 0u, bits == 0u);
}

// The unnormalised inverse transforms of the `count` sequences of length m = 2^log2m held one
// after another in `tile`, each stored in bit-reversed order, in place and in natural order
// (radix-2 decimation in time). Every invocation of the workgroup calls it (m, count uniform).
fn tile_transform(log2m: u32, count: u32, lid: u32) {
    let m = 1u << log2m;
    let butterflies = count * (m / 2u);
    var half = 1u;
    loop {
        if (half >= m) {
            break;
        }
        workgroupBarrier();
        let stride = p.n_fft / (2u * half);
        for (var b = lid; b < butterflies; b = b + FFT_WG) {
            let seq = b >> (log2m - 1u);
            let bb = b & (m / 2u - 1u);
            let k = bb & (half - 1u);
            let i0 = seq * m + ((bb - k) << 1u) + k;
            let t = cmul(twiddle[k * stride], tile[i0 + half]);
            let u = tile[i0];
            tile[i0] = u + t;
            tile[i0 + half] = u - t;
        }
        half = half << 1u;
    }
    workgroupBarrier();
}

// Four-step pass 1 (src -> dst): per spectrum and column j2 < n2 the length-n1 transform of
// x[j2 + n2 j1] over j1, times e^{2 pi i j2 k1 / n_fft}, stored at [k1 n2 + j2]; a workgroup
// takes `cols` adjacent columns.
@compute @workgroup_size(256)
fn fft_columns(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let g = wid.y * nwg.x + wid.x;
    let n = p.n_fft;
    let n1 = 1u << p.log2n1;
    let n2 = n >> p.log2n1;
    let cols = min(TILE / n1, n2);
    let groups_per_spectrum = n2 / cols;
    if (g >= p.n_realisations * 6u * groups_per_spectrum) {
        return;
    }
    let base = (g / groups_per_spectrum) * n;
    let first = (g % groups_per_spectrum) * cols;
    for (var e = lid.x; e < cols * n1; e = e + FFT_WG) {
        let c = e % cols;
        let j = e / cols;
        tile[c * n1 + reversed(j, p.log2n1)] = src[base + first + c + n2 * j];
    }
    tile_transform(p.log2n1, cols, lid.x);
    for (var e = lid.x; e < cols * n1; e = e + FFT_WG) {
        let c = e % cols;
        let k = e / cols;
        dst[base + k * n2 + first + c] = cmul(twiddle_at((first + c) * k), tile[c * n1 + k]);
    }
}

// Four-step pass 2 (src -> dst): per spectrum and row k1 < n1 the length-n2 transform of
// [k1 n2 + j2] over j2, stored in natural order at [k1 + n1 k2]; a workgroup takes `rows`
// adjacent rows.
@compute @workgroup_size(256)
fn fft_rows(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let g = wid.y * nwg.x + wid.x;
    let n = p.n_fft;
    let n1 = 1u << p.log2n1;
    let log2n2 = p.log2n - p.log2n1;
    let n2 = 1u << log2n2;
    let rows = min(TILE / n2, n1);
    let groups_per_spectrum = n1 / rows;
    if (g >= p.n_realisations * 6u * groups_per_spectrum) {
        return;
    }
    let base = (g / groups_per_spectrum) * n;
    let first = (g % groups_per_spectrum) * rows;
    for (var e = lid.x; e < rows * n2; e = e + FFT_WG) {
        let r = e / n2;
        let j = e % n2;
        tile[r * n2 + reversed(j, log2n2)] = src[base + (first + r) * n2 + j];
    }
    tile_transform(log2n2, rows, lid.x);
    for (var e = lid.x; e < rows * n2; e = e + FFT_WG) {
        let r = e % rows;
        let k = e / rows;
        dst[base + first + r + n1 * k] = tile[r * n2 + k];
    }
}

// The eight signals of every step from the transformed spectra (in src).
@compute @workgroup_size(64)
fn combine(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let id = linear_id(wid, nwg, lid);
    let r = id / p.total_steps;
    let t = id % p.total_steps;
    if (r >= p.n_realisations) {
        return;
    }
    let n = p.n_fft;
    let base = r * 6u * n + t;
    let s0 = src[base];
    let sx = src[base + n];
    let sy = src[base + 2u * n];
    let sn = src[base + 3u * n];
    let xy = src[base + 4u * n];
    let pg = src[base + 5u * n];
    // Newman: Re[S_j conj(S_0)].
    series[2u * id] = vec4<f32>(dot(sx, s0), dot(sy, s0), dot(sn, s0), s0.x);
    series[2u * id + 1u] = vec4<f32>(xy.x, xy.y, pg.x, pg.y);
}
