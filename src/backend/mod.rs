//! Backends compute outcomes for a list of realisations of a [`Scenario`], in input order, with
//! no I/O and no printing. No backend reads campaign files: they see only the scenario.

pub mod cpu;
pub mod gpu;

use thiserror::Error;

use crate::outcome::Outcome;
use crate::scenario::matrix::Realisation;
use crate::scenario::Scenario;

/// Why a backend could not compute a batch.
#[derive(Debug, Error)]
pub enum BackendError {
    /// A case uses a feature this backend does not implement (it can still run on the CPU).
    #[error("case {case} cannot run on {backend}: {reason}")]
    Unsupported {
        backend: String,
        case: usize,
        reason: String,
    },
    /// The scenario itself is inconsistent.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The device failed: lost, out of memory, a rejected dispatch or an incomplete result.
    #[error("GPU: {0}")]
    Device(String),
    /// The CPU thread pool could not be built.
    #[error("CPU thread pool: {0}")]
    Pool(String),
    /// A lanes-engine build this CPU does not run was asked for (`dpmc bench --simd`).
    #[error("{0}")]
    Simd(String),
}

/// A way to run realisations.
pub trait Backend: Send + Sync {
    /// Short description for logs and the manifest (e.g. "cpu (rayon, 2 threads)").
    fn describe(&self) -> String;
    /// How many realisations the runner should hand over at a time (results are written to disk
    /// after each batch).
    fn preferred_batch(&self) -> usize;
    /// Put `todo` (realisations of `scenario`) in the order this backend runs fastest (results
    /// do not depend on it: the run writes and summarises in index order). Matrix order by
    /// default.
    fn arrange(&self, _scenario: &Scenario, _todo: &mut [Realisation]) {}
    /// How many realisations of one case this backend steps together in `scenario` (its lane
    /// width; 1 by default): a caller that must run some seeds of a case may run up to the
    /// next multiple of it at little cost, as the capability search does.
    fn lane_width(&self, _scenario: &Scenario) -> usize {
        1
    }
    /// Faults met so far and what was done about them, for the manifest (none by default).
    fn events(&self) -> Vec<String> {
        Vec::new()
    }
    /// Outcomes of `batch`, in the same order; `progress(n)` is called as realisations finish.
    fn run(
        &self,
        scenario: &Scenario,
        batch: &[Realisation],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Outcome>, BackendError>;
}

/// `--backend auto` with a GPU: the GPU, and the CPU path if a GPU batch fails (lost device,
/// failed dispatch, incomplete result). Both compute the same model. `on_fallback` is told once,
/// with the reason (the command line prints it).
pub struct WithFallback {
    pub primary: Box<dyn Backend>,
    pub fallback: Box<dyn Backend>,
    on_fallback: Box<dyn Fn(&BackendError) + Send + Sync>,
    failed: std::sync::atomic::AtomicBool,
    fallback_event: std::sync::Mutex<Option<String>>,
}

impl WithFallback {
    pub fn new(
        primary: Box<dyn Backend>,
        fallback: Box<dyn Backend>,
        on_fallback: Box<dyn Fn(&BackendError) + Send + Sync>,
    ) -> Self {
        Self {
            primary,
            fallback,
            on_fallback,
            failed: Default::default(),
            fallback_event: Default::default(),
        }
    }
}

impl Backend for WithFallback {
    fn lane_width(&self, scenario: &Scenario) -> usize {
        self.primary.lane_width(scenario)
    }

    fn describe(&self) -> String {
        format!(
            "{} (falls back to {})",
            self.primary.describe(),
            self.fallback.describe()
        )
    }

    fn preferred_batch(&self) -> usize {
        self.primary.preferred_batch()
    }

    fn arrange(&self, scenario: &Scenario, todo: &mut [Realisation]) {
        self.primary.arrange(scenario, todo)
    }

    fn events(&self) -> Vec<String> {
        let mut e = self.primary.events();
        e.extend(self.fallback_event.lock().unwrap_or_else(|p| p.into_inner()).clone());
        e.extend(self.fallback.events());
        e
    }

    fn run(
        &self,
        scenario: &Scenario,
        batch: &[Realisation],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Outcome>, BackendError> {
        use std::sync::atomic::Ordering;
        if !self.failed.load(Ordering::Relaxed) {
            match self.primary.run(scenario, batch, progress) {
                Ok(o) => return Ok(o),
                Err(e) => {
                    (self.on_fallback)(&e);
                    let first = batch.first().map_or(0, |r| r.index);
                    *self.fallback_event.lock().unwrap_or_else(|p| p.into_inner()) = Some(format!(
                        "from the batch at index {first} on: {} ({e}); the rest of the run on {}",
                        self.primary.describe(),
                        self.fallback.describe()
                    ));
                    self.failed.store(true, Ordering::Relaxed);
                }
            }
        }
        self.fallback.run(scenario, batch, progress)
    }
}

/// Which backend a user asks for (`--backend`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    /// The CPU reference path (rayon).
    Cpu,
    /// A GPU through wgpu: a hardware GPU, or the adapter named by `adapter`.
    Gpu,
    /// A hardware GPU when present (falling back to the CPU on a failed batch), else the CPU
    /// path; software adapters only by name.
    Auto,
}

/// Build the backend asked for (a CPU one on `engine`). `say` is told when `Auto` does not get what a GPU user may
/// expect (no GPU, or a GPU batch failed and the run went on on the CPU).
pub fn select(
    choice: Choice,
    adapter: Option<&str>,
    threads: usize,
    engine: cpu::CpuEngine,
    say: std::sync::Arc<dyn Fn(&str) + Send + Sync>,
) -> Result<Box<dyn Backend>, BackendError> {
    let gpu = || -> Result<Box<dyn Backend>, BackendError> {
        let pick = match adapter {
            Some(name) => gpu::AdapterChoice::Named(name.to_string()),
            None => gpu::AdapterChoice::Hardware,
        };
        Ok(Box::new(gpu::GpuBackend::new(gpu::GpuContext::new(&pick)?)))
    };
    Ok(match choice {
        Choice::Cpu => Box::new(cpu::CpuBackend::with_engine(threads, engine)?),
        Choice::Gpu => gpu()?,
        Choice::Auto => match gpu() {
            Ok(b) => {
                let say = say.clone();
                Box::new(WithFallback::new(
                    b,
                    Box::new(cpu::CpuBackend::with_engine(threads, engine)?),
                    Box::new(move |e| say(&format!("GPU batch failed ({e}); continuing on the CPU"))),
                ))
            }
            Err(e) => {
                say(&format!("backend auto: no GPU used ({e:#}); running on the CPU"));
                Box::new(cpu::CpuBackend::with_engine(threads, engine)?)
            }
        },
    })
}
