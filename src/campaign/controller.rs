//! `[dp] controller`: a user's control law from a shared library with dpmc's versioned C ABI
//! (`include/dpmc_controller.h`, docs/controller.md), loaded with `libloading` (the maintained
//! cross-platform wrapper of dlopen and LoadLibrary) as a `model::controller::ControlLaw`.
//!
//! The library exports four functions:
//! - `uint32_t dpmc_controller_abi_version(void)`: `model::controller::ABI_VERSION`;
//! - `void *dpmc_controller_create(const dpmc_controller_setup *, char *error, size_t len)`:
//!   one realisation's controller (NULL with a message in `error` where it cannot start);
//! - `int32_t dpmc_controller_step(void *, const dpmc_controller_input *, dpmc_controller_output *)`:
//!   one step (0, or an error code that stops the campaign);
//! - `void dpmc_controller_destroy(void *)`.

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::schema::ControllerSpec;
use super::{invalid, CampaignError};
use crate::model::controller::{
    ControlLaw, ControlRun, ControllerInput, ControllerOutput, ControllerStart, ABI_VERSION,
};
use crate::model::MAX_THRUSTERS;

/// The start of a realisation's controller as the C ABI lays it out (`dpmc_controller_setup`).
#[repr(C)]
struct Setup {
    abi_version: u32,
    n_thrusters: u32,
    dt_s: f64,
    p: [f64; 3],
    d: [f64; 3],
    i: [f64; 3],
    integral_limit: [f64; 3],
    steady_load: [f64; 3],
    thruster_x: [f64; MAX_THRUSTERS],
    thruster_y: [f64; MAX_THRUSTERS],
    max_thrust: [f64; MAX_THRUSTERS],
    n_parameters: u32,
    reserved: u32,
    parameter_names: *const *const c_char,
    parameter_values: *const f64,
    config: *const c_char,
    config_path: *const c_char,
}

/// The size and field offsets (bytes) of `dpmc_controller_setup` as dpmc lays it out, for the
/// test that compares them with a C compiler's (tests/controller.rs).
pub fn setup_layout() -> (usize, Vec<(&'static str, usize)>) {
    use std::mem::offset_of;
    (
        std::mem::size_of::<Setup>(),
        vec![
            ("dt_s", offset_of!(Setup, dt_s)),
            ("steady_load", offset_of!(Setup, steady_load)),
            ("max_thrust", offset_of!(Setup, max_thrust)),
            ("n_parameters", offset_of!(Setup, n_parameters)),
            ("parameter_names", offset_of!(Setup, parameter_names)),
            ("config_path", offset_of!(Setup, config_path)),
        ],
    )
}

type Version = unsafe extern "C" fn() -> u32;
type Create = unsafe extern "C" fn(*const Setup, *mut c_char, usize) -> *mut c_void;
type Step = unsafe extern "C" fn(*mut c_void, *const ControllerInput, *mut ControllerOutput) -> i32;
type Destroy = unsafe extern "C" fn(*mut c_void);

/// A loaded library and its entry points (valid while `_library` is held).
struct Library {
    path: PathBuf,
    create: Create,
    step: Step,
    destroy: Destroy,
    config: CString,
    config_path: CString,
    _library: libloading::Library,
}

/// A control law from a shared library (`[dp] controller`).
#[derive(Clone)]
pub struct CLibraryLaw(Arc<Library>);

impl std::fmt::Debug for CLibraryLaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "CLibraryLaw({})", self.0.path.display())
    }
}

/// One realisation's controller from the library.
struct CRun {
    library: Arc<Library>,
    state: *mut c_void,
}

impl Drop for CRun {
    fn drop(&mut self) {
        // SAFETY: `state` came from this library's create and is destroyed once.
        unsafe { (self.library.destroy)(self.state) }
    }
}

impl ControlRun for CRun {
    fn step(&mut self, input: &ControllerInput, out: &mut ControllerOutput) -> Result<(), String> {
        // SAFETY: the ABI's layouts are the #[repr(C)] structs; the state is this run's.
        let code = unsafe { (self.library.step)(self.state, input, out) };
        if code == 0 {
            Ok(())
        } else {
            Err(format!("dpmc_controller_step returned {code}"))
        }
    }
}

impl ControlLaw for CLibraryLaw {
    fn describe(&self) -> String {
        self.0.path.display().to_string()
    }

    fn start(&self, start: &ControllerStart) -> Result<Box<dyn ControlRun>, String> {
        let lib = &self.0;
        let names: Vec<CString> = start
            .parameters
            .iter()
            .map(|(n, _)| CString::new(n.as_str()).map_err(|_| format!("parameter name {n:?} holds a NUL")))
            .collect::<Result<_, _>>()?;
        let name_ptrs: Vec<*const c_char> = names.iter().map(|n| n.as_ptr()).collect();
        let values: Vec<f64> = start.parameters.iter().map(|(_, v)| *v).collect();
        let g = &start.gains;
        let setup = Setup {
            abi_version: ABI_VERSION,
            n_thrusters: start.n_thrusters as u32,
            dt_s: start.dt_s,
            p: g.p,
            d: g.d,
            i: g.i,
            integral_limit: start.integral_limit,
            steady_load: start.steady_load,
            thruster_x: start.thruster_x,
            thruster_y: start.thruster_y,
            max_thrust: start.max_thrust,
            n_parameters: values.len() as u32,
            reserved: 0,
            parameter_names: name_ptrs.as_ptr(),
            parameter_values: values.as_ptr(),
            config: lib.config.as_ptr(),
            config_path: lib.config_path.as_ptr(),
        };
        let mut error = [0 as c_char; 512];
        // SAFETY: every pointer in `setup` outlives the call; `error` is 512 bytes.
        let state = unsafe { (lib.create)(&setup, error.as_mut_ptr(), error.len()) };
        if state.is_null() {
            error[error.len() - 1] = 0;
            // SAFETY: NUL-terminated just above.
            let why = unsafe { CStr::from_ptr(error.as_ptr()) }.to_string_lossy().into_owned();
            return Err(if why.is_empty() {
                "dpmc_controller_create returned NULL (no message)".into()
            } else {
                why
            });
        }
        Ok(Box::new(CRun {
            library: Arc::clone(&self.0),
            state,
        }))
    }
}

/// The files of `[dp] controller` in campaign `campaign`: the library and its configuration
/// (relative to the campaign's folder).
pub fn files(spec: &ControllerSpec, campaign: &Path) -> Vec<PathBuf> {
    let dir = campaign.parent().unwrap_or(Path::new("."));
    std::iter::once(&spec.library)
        .chain(&spec.config)
        .map(|f| dir.join(f))
        .collect()
}

/// Load `[dp] controller` of campaign `campaign` (paths relative to its folder).
pub fn load(spec: &ControllerSpec, campaign: &Path) -> Result<CLibraryLaw, CampaignError> {
    let dir = campaign.parent().unwrap_or(Path::new("."));
    let path = dir.join(&spec.library);
    let key = "dp.controller.library";
    if !path.is_file() {
        return Err(invalid(
            campaign,
            key,
            format!("no file {}", path.display()),
            "build the controller library (docs/controller.md) and give its path, relative to the campaign file",
        ));
    }
    // SAFETY: loading runs the library's initialisers; the user named it to be run.
    let library = unsafe { libloading::Library::new(&path) }.map_err(|e| {
        invalid(
            campaign,
            key,
            format!("cannot load {}: {e}", path.display()),
            "give a shared library built for this machine",
        )
    })?;
    let missing = |name: &str, e: libloading::Error| {
        invalid(
            campaign,
            key,
            format!("{} exports no `{name}`: {e}", path.display()),
            "export the four functions of include/dpmc_controller.h (extern \"C\", not mangled)",
        )
    };
    // SAFETY: the symbols' types are the ABI's (include/dpmc_controller.h); the version is
    // checked first, before the other layouts are trusted.
    let version = unsafe {
        *library
            .get::<Version>(b"dpmc_controller_abi_version")
            .map_err(|e| missing("dpmc_controller_abi_version", e))?
    };
    // SAFETY: a function of no arguments returning u32.
    let v = unsafe { version() };
    if v != ABI_VERSION {
        return Err(invalid(
            campaign,
            key,
            format!(
                "{} has controller ABI version {v}; this dpmc has version {ABI_VERSION}",
                path.display()
            ),
            format!(
                "rebuild it against include/dpmc_controller.h of this dpmc (DPMC_CONTROLLER_ABI_VERSION {ABI_VERSION})"
            ),
        ));
    }
    // SAFETY: as above.
    let (create, step, destroy) = unsafe {
        (
            *library
                .get::<Create>(b"dpmc_controller_create")
                .map_err(|e| missing("dpmc_controller_create", e))?,
            *library
                .get::<Step>(b"dpmc_controller_step")
                .map_err(|e| missing("dpmc_controller_step", e))?,
            *library
                .get::<Destroy>(b"dpmc_controller_destroy")
                .map_err(|e| missing("dpmc_controller_destroy", e))?,
        )
    };
    let (config, config_path) = match &spec.config {
        None => (String::new(), String::new()),
        Some(_) => {
            let p = files(spec, campaign).pop().expect("the config's path");
            let text = std::fs::read_to_string(&p).map_err(|e| {
                invalid(
                    campaign,
                    "dp.controller.config",
                    format!("cannot read {}: {e}", p.display()),
                    "give the controller's configuration file, relative to the campaign file",
                )
            })?;
            (text, p.display().to_string())
        }
    };
    let nul = |what: &str| {
        invalid(
            campaign,
            "dp.controller.config",
            format!("the {what} holds a NUL byte"),
            "give a text file",
        )
    };
    Ok(CLibraryLaw(Arc::new(Library {
        path,
        create,
        step,
        destroy,
        config: CString::new(config).map_err(|_| nul("configuration"))?,
        config_path: CString::new(config_path).map_err(|_| nul("configuration's path"))?,
        _library: library,
    })))
}

/// The user's controller of DP system `dp` on `vessel` (`[dp] controller` of campaign
/// `campaign`, with its gain set's `controller` parameters), checked by starting it once on the
/// DP's own setup: a controller that refuses its configuration is an error of the campaign,
/// not of a realisation.
pub fn external(
    spec: &ControllerSpec,
    campaign: &Path,
    dp: &crate::model::DpSystem,
    vessel: &crate::model::Vessel,
    parameters: Vec<(String, f64)>,
    dt: f64,
) -> Result<crate::model::controller::ExternalController, CampaignError> {
    let law = load(spec, campaign)?;
    let start = ControllerStart::of(dp, vessel, [0.0; 3], dt, &parameters);
    law.start(&start).map_err(|why| {
        invalid(
            campaign,
            "dp.controller",
            format!("{} refused to start: {why}", law.describe()),
            "fix its configuration (dp.controller.config) or the gain set's `controller` parameters",
        )
    })?;
    Ok(crate::model::controller::ExternalController {
        law: Arc::new(law),
        parameters,
    })
}
