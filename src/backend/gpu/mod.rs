//! The GPU backend: `shaders/sim.wgsl` through wgpu. One invocation per realisation; time advances
//! in dispatches of at most `steps_per_dispatch` steps with the state kept in a storage buffer;
//! statistics accumulate on the GPU and only the per-realisation accumulators come back. Batches
//! are sized to the adapter's buffer limits, so a campaign larger than GPU memory streams
//! through. The sea of a realisation (Philox-keyed amplitudes, phases and directions, looked up in
//! the hydrodynamic database) is set up on the CPU in f64 by `model::sim::start`, the same code
//! the CPU path runs, and uploaded as f32 coefficients.

pub mod layout;
pub mod signals;

use std::time::Instant;

use rayon::prelude::*;
use wgpu::util::DeviceExt;

use super::{Backend, BackendError};

/// A [`BackendError::Device`] with a formatted message.
macro_rules! gpu_error {
    ($($t:tt)*) => {
        BackendError::Device(format!($($t)*))
    };
}
use crate::model::sim::{start, Start};
use crate::outcome::{GpuSource, Outcome};
use crate::scenario::matrix::Realisation;
use crate::scenario::Scenario;
use layout::{GpuCondition, GpuGlobals, GpuState};

/// WGSL sources, concatenated: the shared Philox first, then (for the simulation) the header
/// generated from `layout`.
pub const PHILOX_WGSL: &str = include_str!("../../../shaders/philox.wgsl");
pub const SIM_WGSL: &str = include_str!("../../../shaders/sim.wgsl");
pub const PHILOX_TEST_WGSL: &str = include_str!("../../../shaders/philox_test.wgsl");

pub fn sim_source() -> String {
    format!("{PHILOX_WGSL}\n{}\n{SIM_WGSL}", layout::wgsl_header())
}

pub fn philox_test_source() -> String {
    format!("{PHILOX_WGSL}\n{PHILOX_TEST_WGSL}")
}

/// Loop iterations one invocation may spend in one dispatch (lavapipe stops at 65,535 in total,
/// silently: docs/physics.md section 9).
const ITERATION_BUDGET: u32 = 30_000;
/// Loop iterations of one time step of the kernel, at most (observer, allocation sweeps,
/// thrusters and interaction pairs, wind table).
const STEP_ITERATIONS: u32 = 300;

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
    /// The longest transform done in workgroup memory: [`signals::TILE`] on a hardware GPU (the
    /// four-step FFT, two passes), 1 on a software adapter (the radix-2 Stockham stages, which
    /// lavapipe runs faster: measured in BENCHMARKS.md); `dpmc bench --gpu-fft` and the tests
    /// set it.
    pub fft_tile: usize,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::ComputePipeline,
    fft: signals::FftPipelines,
}

impl GpuContext {
    pub fn new(choice: &AdapterChoice) -> Result<Self, BackendError> {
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
                    gpu_error!("no GPU adapter found: wgpu sees none (install a Vulkan driver: NVIDIA's ICD on a GPU server, or mesa-vulkan-drivers for the lavapipe software adapter)")
                } else {
                    gpu_error!("no hardware GPU: wgpu sees only {}; a software adapter is slower than the CPU path, so it is used only when named, e.g. --adapter llvmpipe", names.join(", "))
                }
            })?,
            AdapterChoice::Named(n) => {
                let needle = n.to_lowercase();
                all.into_iter().find(|a| a.get_info().name.to_lowercase().contains(&needle)).ok_or_else(|| gpu_error!("no adapter named like `{n}`; wgpu sees: {}", if names.is_empty() { "none".to_string() } else { names.join(", ") }))?
            }
        };
        Self::from_adapter(adapter)
    }

    pub fn from_adapter(adapter: wgpu::Adapter) -> Result<Self, BackendError> {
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
        .map_err(|e| gpu_error!("cannot open a device on {}: {e}", info.name))?;
        let pipeline = compile(&device, "sim.wgsl", &sim_source())?;
        let fft = signals::FftPipelines::new(&device)?;
        let fft_tile = if info.device_type == wgpu::DeviceType::Cpu {
            1
        } else {
            signals::TILE
        };
        Ok(Self {
            info,
            limits,
            timestamps,
            fft_tile,
            device,
            queue,
            pipeline,
            fft,
        })
    }

    pub fn describe(&self) -> String {
        format!(
            "gpu ({}, {:?}, {:?}, driver {} {})",
            self.info.name, self.info.device_type, self.info.backend, self.info.driver, self.info.driver_info
        )
    }

    fn wait(&self) -> Result<(), BackendError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| gpu_error!("GPU device lost or poll failed: {e}"))?;
        Ok(())
    }

    /// Largest batch whose buffers fit the adapter's per-binding limit.
    fn batch_limit(&self, scenario: &Scenario) -> usize {
        let max_binding =
            (self.limits.max_storage_buffer_binding_size as u64).min(self.limits.max_buffer_size) as usize;
        let steps = scenario.settings.total_steps() as usize;
        let n_fft = crate::model::waves::fft_len(steps as u64);
        // An upper bound of the components: every grid bin below Nyquist.
        let per = signals::bytes_per_realisation(n_fft, steps, 0).max(std::mem::size_of::<GpuState>());
        // The time loop dispatches one 64-wide workgroup per 64 realisations in x.
        let max_groups = self.limits.max_compute_workgroups_per_dimension.max(1) as usize;
        (max_binding / per).clamp(1, max_groups * 64)
    }

    /// Run realisations; returns outcomes in input order and the GPU time in seconds (from
    /// timestamp queries when supported, else wall clock) with which it was measured.
    pub fn run_timed(
        &self,
        scenario: &Scenario,
        batch: &[Realisation],
    ) -> Result<(Vec<Outcome>, GpuTiming), BackendError> {
        scenario.validate()?;
        for r in batch {
            if let Some(reason) = layout::unsupported(
                scenario.vessel_of(r.case),
                &scenario.cases[r.case].condition,
                scenario.settings.dt,
            ) {
                return Err(BackendError::Unsupported {
                    backend: self.describe(),
                    case: r.case,
                    reason,
                });
            }
        }
        let limit = self.batch_limit(scenario);
        let mut out = Vec::with_capacity(batch.len());
        let mut timing = GpuTiming {
            seconds: 0.0,
            signals_seconds: 0.0,
            how: "wall",
        };
        for chunk in batch.chunks(limit) {
            let (o, t) = self.run_chunk(scenario, chunk)?;
            out.extend(o);
            timing.seconds += t.seconds;
            timing.signals_seconds += t.signals_seconds;
            timing.how = t.how;
        }
        Ok((out, timing))
    }

    /// One batch inside error scopes: out-of-memory and validation errors (buffer creation, a
    /// failed dispatch) come back as errors instead of panicking in wgpu's default handler.
    fn run_chunk(&self, scenario: &Scenario, batch: &[Realisation]) -> Result<(Vec<Outcome>, GpuTiming), BackendError> {
        self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = (|| {
            let packed = Packed::new(scenario, batch);
            let buffers = Buffers::upload(&self.device, &packed);
            let bind = buffers.bind_group(&self.device, &self.pipeline);
            let timer = Timer::new(self);
            let wall = Instant::now();
            // The signals of every step first (fft.wgsl), then the time loop (sim.wgsl).
            let mut enc = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("signals") });
            signals::encode(
                &self.device,
                &self.fft,
                &mut enc,
                &packed.signals,
                &buffers.series,
                timer.as_ref().map(|t| &t.set),
                self.fft_tile,
            );
            self.queue.submit([enc.finish()]);
            self.wait()?;
            let signals_wall = wall.elapsed().as_secs_f64();
            self.dispatch_all(&packed.globals, &bind, &buffers, timer.as_ref())?;
            let total_wall = wall.elapsed().as_secs_f64();
            let timing = match timer.as_ref().and_then(|t| t.seconds(self)) {
                Some((total, signals)) => GpuTiming {
                    seconds: total,
                    signals_seconds: signals,
                    how: "timestamp",
                },
                None => GpuTiming {
                    seconds: total_wall,
                    signals_seconds: signals_wall,
                    how: "wall",
                },
            };
            let states: Vec<GpuState> = map_read(&self.device, &buffers.readback, |b| {
                bytemuck::cast_slice::<u8, GpuState>(b).to_vec()
            })?;
            let outcomes = states
                .iter()
                .zip(&packed.starts)
                .map(|(s, st)| decode(s, st, packed.globals.total_steps))
                .collect::<Result<Vec<_>, BackendError>>()?;
            Ok((outcomes, timing))
        })();
        let validation = pollster::block_on(self.device.pop_error_scope());
        let memory = pollster::block_on(self.device.pop_error_scope());
        if let Some(e) = memory.or(validation) {
            return Err(gpu_error!("GPU batch of {} realisations failed: {e}", batch.len()));
        }
        result
    }

    /// Advance every realisation through all steps, in dispatches of `steps_per_dispatch` steps,
    /// submitted in groups so that no single submission runs long enough to trip a watchdog;
    /// then copy the states (and timestamps) back.
    fn dispatch_all(
        &self,
        globals: &GpuGlobals,
        bind: &wgpu::BindGroup,
        buffers: &Buffers,
        timer: Option<&Timer>,
    ) -> Result<(), BackendError> {
        let dispatches = globals.total_steps.div_ceil(globals.steps_per_dispatch);
        let groups = globals.n_realisations.div_ceil(64);
        let per_submit = 16u32;
        let mut d = 0;
        while d < dispatches {
            let mut enc = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("steps") });
            let n = per_submit.min(dispatches - d);
            for k in 0..n {
                // The batch timer starts at the signals pass and stops after the last step.
                let last = d + k + 1 == dispatches;
                let ts = timer.filter(|_| last).map(|t| wgpu::ComputePassTimestampWrites {
                    query_set: &t.set,
                    beginning_of_pass_write_index: None,
                    end_of_pass_write_index: Some(1),
                });
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("step"),
                    timestamp_writes: ts,
                });
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, bind, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            d += n;
            if d == dispatches {
                enc.copy_buffer_to_buffer(&buffers.states, 0, &buffers.readback, 0, buffers.states.size());
                if let Some(t) = timer {
                    enc.resolve_query_set(&t.set, 0..3, &t.resolve, 0);
                    enc.copy_buffer_to_buffer(&t.resolve, 0, &t.read, 0, 24);
                }
            }
            self.queue.submit([enc.finish()]);
            self.wait()?;
        }
        Ok(())
    }
}

/// A batch packed into the kernels' layouts: per case (vessel, loads, holding), per realisation
/// (initial state) and the inputs of its wave and gust signals.
struct Packed {
    starts: Vec<Start>,
    globals: GpuGlobals,
    conditions: Vec<GpuCondition>,
    states: Vec<GpuState>,
    signals: signals::SignalInputs,
}

impl Packed {
    fn new(scenario: &Scenario, batch: &[Realisation]) -> Self {
        let settings = &scenario.settings;
        let starts: Vec<Start> = batch
            .par_iter()
            .map(|r| {
                start(
                    scenario.vessel_of(r.case),
                    &scenario.cases[r.case].condition,
                    settings,
                    r.seed,
                )
            })
            .collect();
        // Cases in the batch: each gets a slot in `conditions`.
        let mut slot_of = vec![u32::MAX; scenario.cases.len()];
        let mut conditions: Vec<GpuCondition> = Vec::new();
        for (r, st) in batch.iter().zip(&starts) {
            if slot_of[r.case] == u32::MAX {
                slot_of[r.case] = conditions.len() as u32;
                let cond = &scenario.cases[r.case].condition;
                conditions.push(layout::condition(scenario.vessel_of(r.case), cond, st, settings.dt));
            }
        }
        let states = batch
            .iter()
            .zip(&starts)
            .map(|(r, st)| {
                let dp = matches!(scenario.cases[r.case].condition.holding, crate::model::Holding::Dp(_));
                layout::state(st, scenario.vessel_of(r.case), slot_of[r.case], dp)
            })
            .collect();
        let signals = signals::SignalInputs::pack(scenario, batch, &starts, &slot_of, conditions.len());
        let steps_per_dispatch = (ITERATION_BUDGET / STEP_ITERATIONS).max(1);
        Self {
            globals: layout::globals(settings, steps_per_dispatch, batch.len()),
            starts,
            conditions,
            states,
            signals,
        }
    }
}

/// The batch's device buffers, one per binding of `layout::BINDINGS`, and the readback buffer.
struct Buffers {
    bound: Vec<wgpu::Buffer>,
    states: wgpu::Buffer,
    series: wgpu::Buffer,
    readback: wgpu::Buffer,
}

impl Buffers {
    fn upload(dev: &wgpu::Device, p: &Packed) -> Self {
        let make = |label: &str, bytes: &[u8], usage: wgpu::BufferUsages| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytes,
                usage,
            })
        };
        let storage = wgpu::BufferUsages::STORAGE;
        let state_bytes: &[u8] = bytemuck::cast_slice(&p.states);
        let states = make("states", state_bytes, storage | wgpu::BufferUsages::COPY_SRC);
        let series = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("series"),
            size: (p.states.len() * p.signals.steps * 32).max(32) as u64,
            usage: storage,
            mapped_at_creation: false,
        });
        let readback = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: state_bytes.len() as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let bound = layout::BINDINGS
            .iter()
            .map(|&name| match name {
                "g" => make(name, bytemuck::bytes_of(&p.globals), wgpu::BufferUsages::UNIFORM),
                "conditions" => make(name, bytemuck::cast_slice(&p.conditions), storage),
                "states" => states.clone(),
                "series" => series.clone(),
                other => unreachable!("layout::BINDINGS names an unknown buffer {other}"),
            })
            .collect();
        Self {
            bound,
            states,
            series,
            readback,
        }
    }

    fn bind_group(&self, dev: &wgpu::Device, pipeline: &wgpu::ComputePipeline) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = self
            .bound
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("sim"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        })
    }
}

/// Timestamp queries around the whole batch, where the adapter has them.
/// How long a batch took on the GPU: in all, and the signals pass (fft.wgsl) of it (the rest is
/// the time loop), by the adapter's timestamps or, without them, the wall clock.
#[derive(Clone, Copy, Debug)]
pub struct GpuTiming {
    pub seconds: f64,
    pub signals_seconds: f64,
    pub how: &'static str,
}

struct Timer {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
}

impl Timer {
    fn new(ctx: &GpuContext) -> Option<Self> {
        let dev = &ctx.device;
        ctx.timestamps.then(|| Self {
            set: dev.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("ts"),
                ty: wgpu::QueryType::Timestamp,
                count: 3,
            }),
            resolve: dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ts"),
                size: 24,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            read: dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ts-read"),
                size: 24,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            }),
        })
    }

    /// GPU seconds of the whole batch (start of the signals pass to the last step) and of the
    /// signals pass alone, if the adapter gave usable intervals.
    fn seconds(&self, ctx: &GpuContext) -> Option<(f64, f64)> {
        let words: Vec<u64> =
            map_read(&ctx.device, &self.read, |b| bytemuck::cast_slice::<u8, u64>(b).to_vec()).ok()?;
        let period = ctx.queue.get_timestamp_period() as f64 * 1e-9;
        let total = (words[1].wrapping_sub(words[0])) as f64 * period;
        let signals = (words[2].wrapping_sub(words[0])) as f64 * period;
        (total > 0.0 && signals > 0.0 && signals <= total).then_some((total, signals))
    }
}

/// Compile a WGSL compute shader with entry point `main`; a rejected shader is an error naming it,
/// not a panic.
fn compile(device: &wgpu::Device, label: &str, source: &str) -> Result<wgpu::ComputePipeline, BackendError> {
    compile_with(device, label, source, "main", None)
}

/// Compile entry point `entry` of a WGSL module, with an explicit pipeline layout or the
/// shader's own.
fn compile_with(
    device: &wgpu::Device,
    label: &str,
    source: &str,
    entry: &str,
    layout: Option<&wgpu::PipelineLayout>,
) -> Result<wgpu::ComputePipeline, BackendError> {
    device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(label),
        layout,
        module: &module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    });
    if let Some(e) = pollster::block_on(device.pop_error_scope()) {
        return Err(gpu_error!("the GPU driver rejected {label}: {e}"));
    }
    Ok(pipeline)
}

fn map_read<T>(dev: &wgpu::Device, buf: &wgpu::Buffer, f: impl FnOnce(&[u8]) -> T) -> Result<T, BackendError> {
    let slice = buf.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    dev.poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| gpu_error!("GPU poll failed: {e}"))?;
    rx.recv()
        .map_err(|_| gpu_error!("GPU readback never completed"))?
        .map_err(|e| gpu_error!("GPU readback failed: {e}"))?;
    let v = f(&slice.get_mapped_range());
    buf.unmap();
    Ok(v)
}

/// An outcome from the GPU's shifted, compensated sums, column by column as
/// `outcome::columns` says where each one is kept.
fn decode(s: &GpuState, st: &Start, total: u32) -> Result<Outcome, BackendError> {
    if s.counters[0] != total {
        return Err(gpu_error!(
            "GPU result incomplete: a realisation stopped at step {} of {total} (truncated loop or failed dispatch)",
            s.counters[0]
        ));
    }
    let n = s.counters[2].max(1) as f64;
    let flat = |a: &[[f32; 4]], i: usize| a[i / 4][i % 4] as f64;
    let shift = |q: usize| flat(&s.shift, q);
    let sum = |q: usize| s.acc[q][0] as f64 - s.acc[q][1] as f64;
    let mean = |q: usize| shift(q) + sum(q) / n;
    let sd = |q: usize| {
        let m = sum(q) / n;
        ((s.acc[q][2] as f64 - s.acc[q][3] as f64) / n - m * m).max(0.0).sqrt()
    };
    let mut o = Outcome::default();
    let mut later = Vec::new();
    for c in crate::outcome::columns() {
        let v = match c.gpu {
            GpuSource::Mean(q) => mean(q),
            GpuSource::Sd(q) => sd(q),
            GpuSource::Sum(q) => shift(q) * n + sum(q),
            GpuSource::FourSd(q) => 4.0 * sd(q),
            GpuSource::Max(m) => flat(&s.maxima, m),
            GpuSource::OutsideFraction => s.counters[3] as f64 / n,
            GpuSource::ThrusterMean(i) => {
                (flat(&s.thruster_utilisation, 2 * i) - flat(&s.thruster_utilisation, 2 * i + 1)) / n
            }
            GpuSource::ThrusterPeak(i) => flat(&s.thruster_peak, i),
            GpuSource::Host => host_value(&c.name, st),
            GpuSource::FromOthers => {
                later.push(c);
                continue;
            }
        };
        c.set(&mut o, v);
    }
    for c in later {
        let v = from_others(&c.name, &o);
        c.set(&mut o, v);
    }
    Ok(o)
}

/// Columns the host computes from the realisation's start rather than the kernel.
fn host_value(name: &str, st: &Start) -> f64 {
    match name {
        "hs_components_m" => st.sea.as_ref().map_or(0.0, |x| 4.0 * x.m0().sqrt()),
        "failure_time_s" => st.failure.map_or(0.0, |f| f.time_s),
        other => unreachable!("no host value for column {other}"),
    }
}

/// Stored columns that are functions of other columns.
fn from_others(name: &str, o: &Outcome) -> f64 {
    match name {
        "sd_position_m" => o.sd_position_xy[0].hypot(o.sd_position_xy[1]),
        _ => f64::NAN, // derived columns are not stored; `set` ignores the value
    }
}

/// The GPU as a campaign backend. A batch whose device work fails (lost device, failed
/// dispatch, incomplete result) is retried once; a second failure is returned, so that `run`
/// keeps the finished batches and [`super::WithFallback`] (`--backend auto`) can go on on the
/// CPU. What happened is kept for the manifest ([`Backend::events`]).
pub struct GpuBackend {
    pub context: GpuContext,
    /// Fault injection for tests: dispatch attempts (counted from 1 over the backend's life)
    /// that fail as a lost device would. From `DPMC_GPU_FAIL_DISPATCH` ("2" or "2,3").
    fail_dispatches: Vec<usize>,
    dispatches: std::sync::atomic::AtomicUsize,
    events: std::sync::Mutex<Vec<String>>,
}

/// The environment variable that injects GPU dispatch failures (comma-separated attempt numbers).
pub const FAIL_DISPATCH_VAR: &str = "DPMC_GPU_FAIL_DISPATCH";

impl GpuBackend {
    /// The backend on `context`, with any failures `DPMC_GPU_FAIL_DISPATCH` asks for.
    pub fn new(context: GpuContext) -> Self {
        let fail = std::env::var(FAIL_DISPATCH_VAR)
            .map(|v| v.split(',').filter_map(|n| n.trim().parse().ok()).collect())
            .unwrap_or_default();
        Self::with_failures(context, fail)
    }

    /// The backend with injected failures of the given dispatch attempts (tests).
    pub fn with_failures(context: GpuContext, fail_dispatches: Vec<usize>) -> Self {
        Self {
            context,
            fail_dispatches,
            dispatches: Default::default(),
            events: Default::default(),
        }
    }

    fn attempt(&self, scenario: &Scenario, batch: &[Realisation]) -> Result<Vec<Outcome>, BackendError> {
        let k = self.dispatches.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
        if self.fail_dispatches.contains(&k) {
            return Err(BackendError::Device(format!(
                "injected failure of dispatch {k} ({FAIL_DISPATCH_VAR})"
            )));
        }
        Ok(self.context.run_timed(scenario, batch)?.0)
    }

    fn note(&self, event: String) {
        self.events.lock().unwrap_or_else(|e| e.into_inner()).push(event);
    }
}

impl Backend for GpuBackend {
    fn describe(&self) -> String {
        self.context.describe()
    }

    fn preferred_batch(&self) -> usize {
        4096
    }

    fn events(&self) -> Vec<String> {
        self.events.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    fn run(
        &self,
        scenario: &Scenario,
        batch: &[Realisation],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Outcome>, BackendError> {
        let first = batch.first().map_or(0, |r| r.index);
        let what = format!("batch of {} realisations from index {first}", batch.len());
        match self.attempt(scenario, batch) {
            Ok(o) => {
                progress(batch.len() as u64);
                Ok(o)
            }
            Err(BackendError::Device(e)) => {
                let again = self.attempt(scenario, batch);
                match &again {
                    Ok(_) => self.note(format!("{what}: GPU failed ({e}); retried on the GPU: ok")),
                    Err(e2) => self.note(format!("{what}: GPU failed ({e}); retried: failed again ({e2})")),
                }
                let o = again?;
                progress(batch.len() as u64);
                Ok(o)
            }
            Err(e) => Err(e),
        }
    }
}

/// Run Philox on the GPU for a list of (counter, key) pairs (the bit-identity test).
pub fn philox_on_gpu(ctx: &GpuContext, keys: &[([u32; 4], [u32; 2])]) -> Result<Vec<[u32; 4]>, BackendError> {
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
