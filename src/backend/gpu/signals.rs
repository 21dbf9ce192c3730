//! The wave and gust signals of a batch on the GPU (`shaders/fft.wgsl`): the components of each
//! realisation are packed here, scattered into six spectra per realisation, inverse-transformed by
//! a four-step FFT in workgroup memory (two dispatches; radix-2 Stockham stages, one dispatch
//! each, above [`TILE`]^2 bins) and combined into the per-step series the time-loop kernel reads. The
//! CPU path computes the same with `model::synthesis` (docs/physics.md section 2).

use crate::backend::BackendError;
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use crate::model::sim::Start;
use crate::scenario::matrix::Realisation;
use crate::scenario::Scenario;

pub const FFT_WGSL: &str = include_str!("../../../shaders/fft.wgsl");

/// Complex spectra per realisation (S_0, S_X, S_Y, S_N, x + i y, psi + i gust).
pub const SPECTRA: usize = 6;

/// Per-stage parameters of the FFT kernels (mirrors `FftParams` in fft.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct FftParams {
    pub n_fft: u32,
    pub log2n: u32,
    pub stage: u32,
    pub n_realisations: u32,
    pub total_steps: u32,
    pub n_wave: u32,
    pub n_gust: u32,
    /// Four-step split: n1 = 2^log2n1 (0 for the Stockham stages).
    pub log2n1: u32,
}

/// The longest transform fft.wgsl does in workgroup memory (its `TILE`).
pub const TILE: usize = 1024;

/// The four-step split of an `n`-bin grid: log2 n1 with n1 >= n2 = n / n1 and both at most
/// `tile` (at most [`TILE`]); `None` above tile^2 bins (the Stockham stages then).
pub fn four_step_split(n: usize, tile: usize) -> Option<u32> {
    let log2n = n.trailing_zeros();
    let log2n1 = log2n.div_ceil(2);
    (1usize << log2n1 <= tile.min(TILE)).then_some(log2n1)
}

/// Workgroups per spectrum of the two four-step passes (as fft.wgsl counts them): each
/// takes TILE / n1 adjacent columns, then TILE / n2 adjacent rows.
fn four_step_groups(n: usize, log2n1: u32) -> (usize, usize) {
    let (n1, n2) = (1usize << log2n1, n >> log2n1);
    (n2 / (TILE / n1).min(n2), n1 / (TILE / n2).min(n1))
}

/// fft.wgsl's bindings by slot (a naga test checks the shader binds these names here).
pub const BINDINGS: [&str; 11] = [
    "p",
    "wave_amp",
    "wave_factors",
    "wave_bins",
    "gust_amp",
    "gust_bins",
    "realisation_info",
    "src",
    "dst",
    "series",
    "twiddle",
];

/// Bytes of GPU memory per realisation for a record of `steps` steps on an `n_fft` grid: the
/// largest single buffer (a spectrum buffer or the series), for sizing batches to the binding limit.
pub fn bytes_per_realisation(n_fft: usize, steps: usize, n_wave: usize) -> usize {
    (SPECTRA * n_fft * 8).max(steps * 32).max(n_wave * 48)
}

/// The FFT pipelines and their shared explicit bind-group layout.
pub struct FftPipelines {
    layout: wgpu::BindGroupLayout,
    scatter_waves: wgpu::ComputePipeline,
    scatter_gust: wgpu::ComputePipeline,
    stockham: wgpu::ComputePipeline,
    fft_columns: wgpu::ComputePipeline,
    fft_rows: wgpu::ComputePipeline,
    combine: wgpu::ComputePipeline,
}

impl FftPipelines {
    pub fn new(device: &wgpu::Device) -> Result<Self, BackendError> {
        let entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let read = wgpu::BufferBindingType::Storage { read_only: true };
        let write = wgpu::BufferBindingType::Storage { read_only: false };
        let entries: Vec<_> = (0..BINDINGS.len() as u32)
            .map(|b| match b {
                0 => entry(b, wgpu::BufferBindingType::Uniform),
                7..=9 => entry(b, write),
                _ => entry(b, read),
            })
            .collect();
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("fft"),
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("fft"),
            bind_group_layouts: &[&layout],
            push_constant_ranges: &[],
        });
        let make = |entry: &str| super::compile_with(device, "fft.wgsl", FFT_WGSL, entry, Some(&pipeline_layout));
        Ok(Self {
            scatter_waves: make("scatter_waves")?,
            scatter_gust: make("scatter_gust")?,
            stockham: make("stockham")?,
            fft_columns: make("fft_columns")?,
            fft_rows: make("fft_rows")?,
            combine: make("combine")?,
            layout,
        })
    }
}

/// The host side of a batch's signals: per realisation the component amplitudes and, per case
/// (long-crested) or per realisation (spread seas), the drift and RAO factors.
pub struct SignalInputs {
    pub n_fft: usize,
    pub steps: usize,
    pub n_wave: usize,
    pub n_gust: usize,
    wave_amp: Vec<[f32; 2]>,
    wave_factors: Vec<[f32; 4]>,
    wave_bins: Vec<u32>,
    gust_amp: Vec<[f32; 2]>,
    gust_bins: Vec<u32>,
    meta: Vec<[u32; 4]>,
    realisations: usize,
}

impl SignalInputs {
    /// Pack `batch` (with its starts) given each realisation's case slot in the batch.
    pub fn pack(scenario: &Scenario, batch: &[Realisation], starts: &[Start], slot_of: &[u32], slots: usize) -> Self {
        let n_fft = starts.first().map_or(2, |s| s.n_fft);
        let steps = scenario.settings.total_steps() as usize;
        let n_wave = starts
            .iter()
            .map(|s| s.waves.as_ref().map_or(0, |h| h.bins.len()))
            .max()
            .unwrap_or(0);
        let n_gust = starts
            .iter()
            .map(|s| s.gust.as_ref().map_or(0, |h| h.bins.len()))
            .max()
            .unwrap_or(0);
        let (nw, ng) = (n_wave.max(1), n_gust.max(1));
        let mut wave_amp = vec![[0.0f32; 2]; batch.len() * nw];
        let mut wave_bins = vec![0u32; slots * nw];
        let mut gust_amp = vec![[0.0f32; 2]; batch.len() * ng];
        let mut gust_bins = vec![0u32; slots * ng];
        let spread = |r: &Realisation| {
            scenario.cases[r.case]
                .condition
                .waves
                .as_ref()
                .is_some_and(|w| w.spreading.is_some())
        };
        let spread_sets = batch.iter().filter(|r| spread(r)).count();
        let mut wave_factors = vec![[0.0f32; 4]; (slots + spread_sets) * nw * 3];
        let mut meta = Vec::with_capacity(batch.len());
        let mut filled = vec![false; slots];
        let mut next_spread = slots;
        for (k, (r, st)) in batch.iter().zip(starts).enumerate() {
            let slot = slot_of[r.case] as usize;
            let mut set = slot;
            if let Some(h) = &st.waves {
                for (i, c) in h.coefs.iter().enumerate() {
                    wave_amp[k * nw + i] = [c[0][0] as f32, c[0][1] as f32];
                }
                let own = spread(r);
                if own {
                    set = next_spread;
                    next_spread += 1;
                }
                if own || !filled[slot] {
                    filled[slot] = true;
                    for (i, c) in h.coefs.iter().enumerate() {
                        // Factors: each coefficient over the amplitude (drift T real, RAOs complex).
                        let a = c[0];
                        let m2 = a[0] * a[0] + a[1] * a[1];
                        let f: [[f64; 2]; 6] = std::array::from_fn(|j| {
                            let z = c[j + 1];
                            if m2 > 0.0 {
                                [(z[0] * a[0] + z[1] * a[1]) / m2, (z[1] * a[0] - z[0] * a[1]) / m2]
                            } else {
                                [0.0, 0.0]
                            }
                        });
                        let b = (set * nw + i) * 3;
                        let q = |x: f64| x as f32;
                        wave_factors[b] = [q(f[0][0]), q(f[0][1]), q(f[1][0]), q(f[1][1])];
                        wave_factors[b + 1] = [q(f[2][0]), q(f[2][1]), q(f[3][0]), q(f[3][1])];
                        wave_factors[b + 2] = [q(f[4][0]), q(f[4][1]), q(f[5][0]), q(f[5][1])];
                        wave_bins[slot * nw + i] = h.bins[i] as u32;
                    }
                }
            }
            if let Some(h) = &st.gust {
                for (i, c) in h.coefs.iter().enumerate() {
                    gust_amp[k * ng + i] = [c[0][0] as f32, c[0][1] as f32];
                    gust_bins[slot * ng + i] = h.bins[i] as u32;
                }
            }
            let nw_r = st.waves.as_ref().map_or(0, |h| h.bins.len()) as u32;
            let ng_r = st.gust.as_ref().map_or(0, |h| h.bins.len()) as u32;
            meta.push([slot as u32, set as u32, nw_r, ng_r]);
        }
        Self {
            n_fft,
            steps,
            n_wave,
            n_gust,
            wave_amp,
            wave_factors,
            wave_bins,
            gust_amp,
            gust_bins,
            meta,
            realisations: batch.len(),
        }
    }
}

/// A dispatch of `invocations` (64 a workgroup) as a 2-D grid within the per-dimension limit.
fn groups(invocations: usize) -> (u32, u32) {
    let g = invocations.div_ceil(64).max(1);
    let x = g.min(65_535);
    (x as u32, g.div_ceil(x) as u32)
}

/// Compute the signals of every step of every realisation of the batch into `series`
/// (`2 * realisations * steps` vec4), encoding the work on `enc`.
/// `timestamp` (the batch timer) is written at the beginning (query 0) and end (query 2) of
/// the pass. `tile`: the longest transform done in workgroup memory ([`four_step_split`]).
pub fn encode(
    device: &wgpu::Device,
    fft: &FftPipelines,
    enc: &mut wgpu::CommandEncoder,
    inputs: &SignalInputs,
    series: &wgpu::Buffer,
    timestamp: Option<&wgpu::QuerySet>,
    tile: usize,
) {
    let n = inputs.n_fft;
    let log2n = n.trailing_zeros();
    let split = four_step_split(n, tile);
    let storage = |label: &str, bytes: &[u8], extra: wgpu::BufferUsages| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytes,
            usage: wgpu::BufferUsages::STORAGE | extra,
        })
    };
    let none = wgpu::BufferUsages::empty();
    let wave_amp = storage("wave_amp", bytemuck::cast_slice(&inputs.wave_amp), none);
    let wave_factors = storage("wave_factors", bytemuck::cast_slice(&inputs.wave_factors), none);
    let wave_bins = storage("wave_bins", bytemuck::cast_slice(&inputs.wave_bins), none);
    let gust_amp = storage("gust_amp", bytemuck::cast_slice(&inputs.gust_amp), none);
    let gust_bins = storage("gust_bins", bytemuck::cast_slice(&inputs.gust_bins), none);
    let meta = storage("meta", bytemuck::cast_slice(&inputs.meta), none);
    let twiddle: Vec<[f32; 2]> = (0..n / 2)
        .map(|t| {
            let (s, c) = (2.0 * std::f64::consts::PI * t as f64 / n as f64).sin_cos();
            [c as f32, s as f32]
        })
        .collect();
    let twiddle = storage("twiddle", bytemuck::cast_slice(&twiddle), none);
    let spectrum_bytes = (inputs.realisations * SPECTRA * n * 8) as u64;
    let spectrum = |label: &str| {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: spectrum_bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    };
    let (a, b) = (spectrum("spectrum_a"), spectrum("spectrum_b"));
    let params = |stage: u32| FftParams {
        n_fft: n as u32,
        log2n,
        stage,
        n_realisations: inputs.realisations as u32,
        total_steps: inputs.steps as u32,
        n_wave: inputs.n_wave.max(1) as u32,
        n_gust: inputs.n_gust.max(1) as u32,
        log2n1: split.unwrap_or(0),
    };
    // One bind group per stage: its parameters, and src/dst swapped stage by stage.
    let bind = |stage: u32, src: &wgpu::Buffer, dst: &wgpu::Buffer| {
        let p = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("fft params"),
            contents: bytemuck::bytes_of(&params(stage)),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let buffers = [
            &p,
            &wave_amp,
            &wave_factors,
            &wave_bins,
            &gust_amp,
            &gust_bins,
            &meta,
            src,
            dst,
            series,
            &twiddle,
        ];
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, buf)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: buf.as_entire_binding(),
            })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("fft"),
            layout: &fft.layout,
            entries: &entries,
        })
    };
    enc.clear_buffer(&a, 0, None);
    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: Some("signals"),
        timestamp_writes: timestamp.map(|set| wgpu::ComputePassTimestampWrites {
            query_set: set,
            beginning_of_pass_write_index: Some(0),
            end_of_pass_write_index: Some(2),
        }),
    });
    let first = bind(0, &a, &b);
    let run = |pass: &mut wgpu::ComputePass,
               pipeline: &wgpu::ComputePipeline,
               group: &wgpu::BindGroup,
               invocations: usize| {
        let (x, y) = groups(invocations);
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.dispatch_workgroups(x, y, 1);
    };
    run(
        &mut pass,
        &fft.scatter_waves,
        &first,
        inputs.realisations * inputs.n_wave.max(1),
    );
    run(
        &mut pass,
        &fft.scatter_gust,
        &first,
        inputs.realisations * inputs.n_gust.max(1),
    );
    let mut result_in_a = true;
    let spectra = inputs.realisations * SPECTRA;
    // Each pass: a pipeline and its invocations (64 per workgroup, as `groups` counts them).
    let passes: Vec<(&wgpu::ComputePipeline, usize)> = match split {
        Some(log2n1) => {
            let (columns, rows) = four_step_groups(n, log2n1);
            vec![
                (&fft.fft_columns, spectra * columns * 64),
                (&fft.fft_rows, spectra * rows * 64),
            ]
        }
        None => (0..log2n).map(|_| (&fft.stockham, spectra * n / 2)).collect(),
    };
    for (stage, (pipeline, invocations)) in passes.into_iter().enumerate() {
        let group = if result_in_a {
            bind(stage as u32, &a, &b)
        } else {
            bind(stage as u32, &b, &a)
        };
        run(&mut pass, pipeline, &group, invocations);
        result_in_a = !result_in_a;
    }
    let last = if result_in_a { bind(0, &a, &b) } else { bind(0, &b, &a) };
    run(&mut pass, &fft.combine, &last, inputs.realisations * inputs.steps);
}
