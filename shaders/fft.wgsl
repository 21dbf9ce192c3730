// The wave and gust signals of whole records on the GPU: the WGSL mirror of
// src/model/synthesis.rs (see it and docs/physics.md section 2). Per realisation, six complex
// spectra of n_fft bins are filled from the components (scatter_waves, then scatter_gust), turned
// into time series by an inverse radix-2 Stockham FFT (one dispatch per stage, ping-pong between
// two buffers, twiddles from a table computed in f64 on the host), and combined into the eight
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
    pad: u32,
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
