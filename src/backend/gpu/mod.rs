//! The GPU backend: `shaders/sim.wgsl` through wgpu. One invocation per realisation; time advances
//! in dispatches of at most `steps_per_dispatch` steps with the state kept in a storage buffer;
//! statistics accumulate on the GPU and only the per-realisation accumulators come back. Batches
//! are sized to the adapter's buffer limits, so a campaign larger than GPU memory streams
//! through. The sea of a realisation (Philox-keyed amplitudes, phases and directions, looked up in
//! the hydrodynamic database) is set up on the CPU in f64 by `model::sim::start`, the same code
//! the CPU path runs, and uploaded as f32 coefficients.

pub mod layout;

use std::time::Instant;

use anyhow::{anyhow, bail, Context};
use rayon::prelude::*;
use wgpu::util::DeviceExt;

use super::Backend;
use crate::campaign::Campaign;
use crate::matrix::Realisation;
use crate::model::sim::{start, Outcome};
use layout::{GpuCondition, GpuGlobals, GpuState};

/// WGSL sources, concatenated: the shared Philox first.
pub const PHILOX_WGSL: &str = include_str!("../../../shaders/philox.wgsl");
pub const SIM_WGSL: &str = include_str!("../../../shaders/sim.wgsl");
pub const PHILOX_TEST_WGSL: &str = include_str!("../../../shaders/philox_test.wgsl");

pub fn sim_source() -> String {
    format!("{PHILOX_WGSL}\n{SIM_WGSL}")
}

pub fn philox_test_source() -> String {
    format!("{PHILOX_WGSL}\n{PHILOX_TEST_WGSL}")
}

/// Loop iterations one invocation may spend in one dispatch (lavapipe stops at 65,535 in total,
/// silently: physics.md section 9).
const ITERATION_BUDGET: u32 = 30_000;

/// Which adapter to use.
#[derive(Clone, Debug)]
pub enum AdapterChoice {
    /// A hardware GPU (discrete, integrated or virtual); software adapters are refused.
    Hardware,
    /// The first adapter whose name contains this text (case-insensitive), e.g. "llvmpipe".
    Named(String),
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(&wgpu::InstanceDescriptor::from_env_or_default())
}

/// Every adapter wgpu sees.
pub fn adapters() -> Vec<wgpu::Adapter> {
    instance().enumerate_adapters(wgpu::Backends::all())
}

pub fn is_hardware(info: &wgpu::AdapterInfo) -> bool {
    matches!(
        info.device_type,
        wgpu::DeviceType::DiscreteGpu | wgpu::DeviceType::IntegratedGpu | wgpu::DeviceType::VirtualGpu
    )
}

/// A device with the simulation pipeline, built once and reused for every batch.
pub struct GpuContext {
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    pub timestamps: bool,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::ComputePipeline,
}

impl GpuContext {
    pub fn new(choice: &AdapterChoice) -> anyhow::Result<Self> {
        let all = adapters();
        let names: Vec<String> = all
            .iter()
            .map(|a| {
                format!(
                    "{} ({:?}, {:?})",
                    a.get_info().name,
                    a.get_info().device_type,
                    a.get_info().backend
                )
            })
            .collect();
        let adapter = match choice {
            AdapterChoice::Hardware => all.into_iter().find(|a| is_hardware(&a.get_info())).ok_or_else(|| {
                if names.is_empty() {
                    anyhow!("no GPU adapter found: wgpu sees none (install a Vulkan driver: NVIDIA's ICD on a GPU server, or mesa-vulkan-drivers for the lavapipe software adapter)")
                } else {
                    anyhow!("no hardware GPU: wgpu sees only {}; a software adapter is slower than the CPU path, so it is used only when named, e.g. --adapter llvmpipe", names.join(", "))
                }
            })?,
            AdapterChoice::Named(n) => {
                let needle = n.to_lowercase();
                all.into_iter().find(|a| a.get_info().name.to_lowercase().contains(&needle)).ok_or_else(|| anyhow!("no adapter named like `{n}`; wgpu sees: {}", if names.is_empty() { "none".to_string() } else { names.join(", ") }))?
            }
        };
        Self::from_adapter(adapter)
    }

    pub fn from_adapter(adapter: wgpu::Adapter) -> anyhow::Result<Self> {
        let info = adapter.get_info();
        let limits = adapter.limits();
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let features = if timestamps {
            wgpu::Features::TIMESTAMP_QUERY
        } else {
            wgpu::Features::empty()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("dpmc"),
            required_features: features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .with_context(|| format!("cannot open a device on {}", info.name))?;
        let pipeline = compile(&device, "sim.wgsl", &sim_source())?;
        Ok(Self {
            info,
            limits,
            timestamps,
            device,
            queue,
            pipeline,
        })
    }

    pub fn describe(&self) -> String {
        format!(
            "gpu ({}, {:?}, {:?}, driver {} {})",
            self.info.name, self.info.device_type, self.info.backend, self.info.driver, self.info.driver_info
        )
    }

    fn wait(&self) -> anyhow::Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| anyhow!("GPU device lost or poll failed: {e}"))?;
        Ok(())
    }

    /// Largest batch whose buffers fit the adapter's per-binding limit.
    fn batch_limit(&self, n_wave: usize, n_gust: usize, factored: bool) -> usize {
        let max_binding =
            (self.limits.max_storage_buffer_binding_size as u64).min(self.limits.max_buffer_size) as usize;
        let per = (n_wave.max(1) * if factored { 8 } else { 64 })
            .max(n_gust.max(1) * 8)
            .max(std::mem::size_of::<GpuState>());
        (max_binding / per).clamp(1, 65_535 * 64)
    }

    /// Run realisations; returns outcomes in input order and the GPU time in seconds (from
    /// timestamp queries when supported, else wall clock) with which it was measured.
    pub fn run_timed(
        &self,
        campaign: &Campaign,
        batch: &[Realisation],
    ) -> anyhow::Result<(Vec<Outcome>, f64, &'static str)> {
        for r in batch {
            if let Some(why) = layout::unsupported(&campaign.vessel, &campaign.conditions[r.condition].condition) {
                bail!("condition {} cannot run on the GPU kernel: {why}", r.condition);
            }
        }
        let n_wave = campaign
            .conditions
            .iter()
            .map(|c| c.condition.waves.as_ref().map_or(0, |w| w.frequencies.omega.len()))
            .max()
            .unwrap_or(0);
        let n_gust = campaign
            .conditions
            .iter()
            .map(|c| {
                c.condition
                    .wind
                    .as_ref()
                    .and_then(|w| w.gust.as_ref())
                    .map_or(0, |g| g.omega.len())
            })
            .max()
            .unwrap_or(0);
        let limit = self.batch_limit(n_wave, n_gust, factored(campaign, batch));
        let mut out = Vec::with_capacity(batch.len());
        let mut seconds = 0.0;
        let mut how = "wall";
        for chunk in batch.chunks(limit) {
            let (o, s, h) = self.run_chunk(campaign, chunk, n_wave, n_gust)?;
            out.extend(o);
            seconds += s;
            how = h;
        }
        Ok((out, seconds, how))
    }

    /// One batch inside error scopes: out-of-memory and validation errors (buffer creation, a
    /// failed dispatch) come back as errors instead of panicking in wgpu's default handler.
    fn run_chunk(
        &self,
        campaign: &Campaign,
        batch: &[Realisation],
        n_wave: usize,
        n_gust: usize,
    ) -> anyhow::Result<(Vec<Outcome>, f64, &'static str)> {
        self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = self.run_chunk_inner(campaign, batch, n_wave, n_gust);
        let validation = pollster::block_on(self.device.pop_error_scope());
        let memory = pollster::block_on(self.device.pop_error_scope());
        if let Some(e) = memory.or(validation) {
            bail!("GPU batch of {} realisations failed: {e}", batch.len());
        }
        result
    }

    fn run_chunk_inner(
        &self,
        campaign: &Campaign,
        batch: &[Realisation],
        n_wave: usize,
        n_gust: usize,
    ) -> anyhow::Result<(Vec<Outcome>, f64, &'static str)> {
        let settings = &campaign.settings;
        let starts: Vec<_> = batch
            .par_iter()
            .map(|r| {
                start(
                    &campaign.vessel,
                    &campaign.conditions[r.condition].condition,
                    settings,
                    r.seed,
                )
            })
            .collect();
        // Conditions and their phase increments (the frequency set is shared per condition).
        let mut cond_index = vec![u32::MAX; campaign.conditions.len()];
        let mut conditions: Vec<GpuCondition> = Vec::new();
        let mut wave_inc: Vec<[u32; 2]> = Vec::new();
        let mut gust_inc: Vec<[u32; 2]> = Vec::new();
        let inc_words = |omega: &[f64], n: usize| -> Vec<[u32; 2]> {
            (0..n)
                .map(|i| {
                    let p = omega
                        .get(i)
                        .map_or(0, |&w| crate::model::phasor::phase_increment(w, settings.dt));
                    [p as u32, (p >> 32) as u32]
                })
                .collect()
        };
        for (r, st) in batch.iter().zip(&starts) {
            if cond_index[r.condition] == u32::MAX {
                cond_index[r.condition] = conditions.len() as u32;
                let cond = &campaign.conditions[r.condition].condition;
                conditions.push(layout::condition(&campaign.vessel, cond, st));
                wave_inc.extend(inc_words(st.waves.as_ref().map_or(&[][..], |h| &h.omega), n_wave));
                gust_inc.extend(inc_words(st.gust.as_ref().map_or(&[][..], |h| &h.omega), n_gust));
            }
        }
        // Long-crested seas: every realisation of a condition shares its RAOs and drift
        // coefficients, so only the complex amplitude (8 bytes per component) is per realisation
        // and the per-condition factors sit in `wave_base`. Spread seas give each component its
        // own direction: then the full 7 complex coefficients travel per realisation.
        let factored = factored(campaign, batch);
        let mut wave_base: Vec<[f32; 4]> = vec![[0.0; 4]; 3];
        if factored {
            wave_base = vec![[0.0; 4]; conditions.len() * n_wave.max(1) * 3];
            for (ci, &slot) in cond_index.iter().enumerate() {
                if slot == u32::MAX {
                    continue;
                }
                let Some(w) = &campaign.conditions[ci].condition.waves else {
                    continue;
                };
                let v = &campaign.vessel;
                for (i, &om) in w.frequencies.omega.iter().enumerate() {
                    let t = v.hydro.drift_coefficient(om, w.direction).map(|x| x as f32);
                    let h = v
                        .hydro
                        .point_rao(om, w.direction, v.measurement_point)
                        .map(|c| c.map(|x| x as f32));
                    let b = (slot as usize * n_wave + i) * 3;
                    wave_base[b] = [t[0], t[1], t[2], h[0][0]];
                    wave_base[b + 1] = [h[0][1], h[1][0], h[1][1], h[2][0]];
                    wave_base[b + 2] = [h[2][1], 0.0, 0.0, 0.0];
                }
            }
        }
        let per_realisation = if factored { 0 } else { n_wave.max(1) * 4 };
        let mut wave_coef: Vec<[f32; 4]> = vec![[0.0; 4]; (batch.len() * per_realisation).max(1)];
        let mut wave_amp: Vec<[f32; 2]> = vec![[0.0; 2]; if factored { batch.len() * n_wave.max(1) } else { 1 }];
        let mut gust_coef: Vec<[f32; 2]> = vec![[0.0; 2]; batch.len() * n_gust.max(1)];
        let mut states: Vec<GpuState> = Vec::with_capacity(batch.len());
        for (k, (r, st)) in batch.iter().zip(&starts).enumerate() {
            if let (Some(h), true) = (&st.waves, factored) {
                for (i, c) in h.coefs.iter().enumerate() {
                    wave_amp[k * n_wave + i] = [c[0][0] as f32, c[0][1] as f32];
                }
            } else if let Some(h) = &st.waves {
                for (i, c) in h.coefs.iter().enumerate() {
                    let f = |a: [f64; 2]| [a[0] as f32, a[1] as f32];
                    let base = (k * n_wave + i) * 4;
                    let [a, b, cc, d, e, ff, gg] = c.map(f);
                    wave_coef[base] = [a[0], a[1], b[0], b[1]];
                    wave_coef[base + 1] = [cc[0], cc[1], d[0], d[1]];
                    wave_coef[base + 2] = [e[0], e[1], ff[0], ff[1]];
                    wave_coef[base + 3] = [gg[0], gg[1], 0.0, 0.0];
                }
            }
            if let Some(h) = &st.gust {
                for (i, c) in h.coefs.iter().enumerate() {
                    gust_coef[k * n_gust + i] = [c[0][0] as f32, c[0][1] as f32];
                }
            }
            let dp = matches!(
                campaign.conditions[r.condition].condition.holding,
                crate::model::Holding::Dp(_)
            );
            states.push(layout::state(st, cond_index[r.condition], dp));
        }
        if wave_inc.is_empty() {
            wave_inc.push([0, 0]);
        }
        if gust_inc.is_empty() {
            gust_inc.push([0, 0]);
        }
        let total = (settings.warmup_steps() + settings.record_steps()) as u32;
        let per_step = n_wave as u32 + n_gust as u32 + 300;
        let steps_per_dispatch = (ITERATION_BUDGET / per_step).max(1);
        let globals = GpuGlobals {
            n_wave: n_wave as u32,
            n_gust: n_gust as u32,
            steps_per_dispatch,
            total_steps: total,
            warm_steps: settings.warmup_steps() as u32,
            n_realisations: batch.len() as u32,
            dt: settings.dt as f32,
            rho_air: campaign.vessel.rho_air as f32,
            factored: factored as u32,
            pad0: 0,
            pad1: 0,
            pad2: 0,
        };
        let dev = &self.device;
        let storage = |label: &str, bytes: &[u8]| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytes,
                usage: wgpu::BufferUsages::STORAGE,
            })
        };
        let globals_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("globals"),
            contents: bytemuck::bytes_of(&globals),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let cond_buf = storage("conditions", bytemuck::cast_slice(&conditions));
        let winc_buf = storage("wave_inc", bytemuck::cast_slice(&wave_inc));
        let wcoef_buf = storage("wave_coef", bytemuck::cast_slice(&wave_coef));
        let wamp_buf = storage("wave_amp", bytemuck::cast_slice(&wave_amp));
        let wbase_buf = storage("wave_base", bytemuck::cast_slice(&wave_base));
        let ginc_buf = storage("gust_inc", bytemuck::cast_slice(&gust_inc));
        let gcoef_buf = storage("gust_coef", bytemuck::cast_slice(&gust_coef));
        let state_bytes: &[u8] = bytemuck::cast_slice(&states);
        let state_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("states"),
            contents: state_bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        });
        let readback = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: state_bytes.len() as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("sim"),
            layout: &self.pipeline.get_bind_group_layout(0),
            entries: &[
                &globals_buf,
                &cond_buf,
                &winc_buf,
                &wcoef_buf,
                &ginc_buf,
                &gcoef_buf,
                &state_buf,
                &wamp_buf,
                &wbase_buf,
            ]
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect::<Vec<_>>(),
        });
        let dispatches = total.div_ceil(steps_per_dispatch);
        let groups = (batch.len() as u32).div_ceil(64);
        let query = self.timestamps.then(|| {
            let set = dev.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("ts"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            });
            let resolve = dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ts"),
                size: 16,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let read = dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ts-read"),
                size: 16,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            });
            (set, resolve, read)
        });
        let wall = Instant::now();
        // Submit in groups of dispatches so that no single submission runs long enough to trip a
        // watchdog, and wait between them.
        let per_submit = 16u32;
        let mut d = 0;
        while d < dispatches {
            let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("steps") });
            let n = per_submit.min(dispatches - d);
            for k in 0..n {
                let first = d == 0 && k == 0;
                let last = d + k + 1 == dispatches;
                let ts = query
                    .as_ref()
                    .filter(|_| first || last)
                    .map(|(set, _, _)| wgpu::ComputePassTimestampWrites {
                        query_set: set,
                        beginning_of_pass_write_index: first.then_some(0),
                        end_of_pass_write_index: last.then_some(1),
                    });
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("step"),
                    timestamp_writes: ts,
                });
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            d += n;
            if d == dispatches {
                enc.copy_buffer_to_buffer(&state_buf, 0, &readback, 0, state_bytes.len() as u64);
                if let Some((set, resolve, read)) = &query {
                    enc.resolve_query_set(set, 0..2, resolve, 0);
                    enc.copy_buffer_to_buffer(resolve, 0, read, 0, 16);
                }
            }
            self.queue.submit([enc.finish()]);
            self.wait()?;
        }
        let wall_s = wall.elapsed().as_secs_f64();
        let (secs, how) = match &query {
            Some((_, _, read)) => {
                let words: Vec<u64> = map_read(dev, read, |b| bytemuck::cast_slice::<u8, u64>(b).to_vec())?;
                let ns = (words[1].wrapping_sub(words[0])) as f64 * self.queue.get_timestamp_period() as f64;
                if ns > 0.0 {
                    (ns * 1e-9, "timestamp")
                } else {
                    (wall_s, "wall")
                }
            }
            None => (wall_s, "wall"),
        };
        let result: Vec<GpuState> = map_read(dev, &readback, |b| bytemuck::cast_slice::<u8, GpuState>(b).to_vec())?;
        let outcomes = result
            .iter()
            .zip(&starts)
            .map(|(s, st)| outcome(s, st, total))
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok((outcomes, secs, how))
    }
}

/// Whether a batch can use the factored wave layout: no condition in it has spread seas.
fn factored(campaign: &Campaign, batch: &[Realisation]) -> bool {
    batch.iter().all(|r| {
        campaign.conditions[r.condition]
            .condition
            .waves
            .as_ref()
            .is_none_or(|w| w.spreading.is_none())
    })
}

/// Compile a WGSL compute shader with entry point `main`; a rejected shader is an error naming it,
/// not a panic.
fn compile(device: &wgpu::Device, label: &str, source: &str) -> anyhow::Result<wgpu::ComputePipeline> {
    device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(label),
        layout: None,
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    if let Some(e) = pollster::block_on(device.pop_error_scope()) {
        bail!("the GPU driver rejected {label}: {e}");
    }
    Ok(pipeline)
}

fn map_read<T>(dev: &wgpu::Device, buf: &wgpu::Buffer, f: impl FnOnce(&[u8]) -> T) -> anyhow::Result<T> {
    let slice = buf.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    dev.poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| anyhow!("GPU poll failed: {e}"))?;
    rx.recv()
        .context("GPU readback never completed")?
        .map_err(|e| anyhow!("GPU readback failed: {e}"))?;
    let v = f(&slice.get_mapped_range());
    buf.unmap();
    Ok(v)
}

/// Means and standard deviations from the GPU's shifted, compensated sums.
fn outcome(s: &GpuState, st: &crate::model::sim::Start, total: u32) -> anyhow::Result<Outcome> {
    if s.counters[0] != total {
        bail!(
            "GPU result incomplete: a realisation stopped at step {} of {total} (truncated loop or failed dispatch)",
            s.counters[0]
        );
    }
    let n = s.counters[2].max(1) as f64;
    let shift = |q: usize| s.shift[q / 4][q % 4] as f64;
    let mean = |q: usize| shift(q) + (s.acc[q][0] as f64 - s.acc[q][1] as f64) / n;
    let sd = |q: usize| {
        let m = (s.acc[q][0] as f64 - s.acc[q][1] as f64) / n;
        ((s.acc[q][2] as f64 - s.acc[q][3] as f64) / n - m * m).max(0.0).sqrt()
    };
    let (sx, sy) = (sd(6), sd(7));
    Ok(Outcome {
        mean_force: [mean(0), mean(1), mean(2)],
        sd_force: [sd(0), sd(1), sd(2)],
        mean_delivered: [mean(3), mean(4), mean(5)],
        max_force: s.maxima[0] as f64,
        mean_position: [mean(6), mean(7)],
        sd_position_xy: [sx, sy],
        sd_position: (sx * sx + sy * sy).sqrt(),
        radius_max: s.maxima[1] as f64,
        sd_heading_deg: sd(8),
        max_heading_deg: s.maxima[2] as f64,
        max_thrust_utilisation: s.maxima[3] as f64,
        hs_components: st.sea.as_ref().map_or(0.0, |x| 4.0 * x.m0().sqrt()),
        hs_record: 4.0 * sd(9),
    })
}

/// The GPU as a campaign backend.
pub struct GpuBackend {
    pub context: GpuContext,
}

impl Backend for GpuBackend {
    fn describe(&self) -> String {
        self.context.describe()
    }

    fn preferred_batch(&self) -> usize {
        4096
    }

    fn run(
        &self,
        campaign: &Campaign,
        batch: &[Realisation],
        progress: &(dyn Fn(u64) + Sync),
    ) -> anyhow::Result<Vec<Outcome>> {
        let (o, _, _) = self.context.run_timed(campaign, batch)?;
        progress(batch.len() as u64);
        Ok(o)
    }
}

/// Run Philox on the GPU for a list of (counter, key) pairs (the bit-identity test).
pub fn philox_on_gpu(ctx: &GpuContext, keys: &[([u32; 4], [u32; 2])]) -> anyhow::Result<Vec<[u32; 4]>> {
    let dev = &ctx.device;
    let pipeline = compile(dev, "philox_test.wgsl", &philox_test_source())?;
    let packed: Vec<[u32; 8]> = keys
        .iter()
        .map(|(c, k)| [c[0], c[1], c[2], c[3], k[0], k[1], 0, 0])
        .collect();
    let input = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("keys"),
        contents: bytemuck::cast_slice(&packed),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let size = (keys.len() * 16) as u64;
    let output = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("words"),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let read = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("read"),
        size,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: input.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: output.as_entire_binding(),
            },
        ],
    });
    let mut enc = dev.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups((keys.len() as u32).div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&output, 0, &read, 0, size);
    ctx.queue.submit([enc.finish()]);
    map_read(dev, &read, |b| bytemuck::cast_slice::<u8, [u32; 4]>(b).to_vec())
}
