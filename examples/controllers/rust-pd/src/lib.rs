//! A PD(+I) controller for dpmc in Rust: the built-in control law of dpmc's reference engine
//! (docs/controller.md), equal to it bit for bit (tests/controller.rs), as a `cdylib` with the
//! C ABI of `include/dpmc_controller.h`. The layouts below are that header's. A parameter
//! `p_scale` (default 1) multiplies the proportional gains.

use std::ffi::{c_char, c_void, CStr};

const ABI_VERSION: u32 = 1;
const MAX_THRUSTERS: usize = 8;

#[repr(C)]
pub struct Setup {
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

#[repr(C)]
pub struct Input {
    time_s: f64,
    measured: [f64; 3],
    estimate: [f64; 3],
    estimate_rate: [f64; 3],
    error_body: [f64; 3],
    velocity_body: [f64; 3],
    wind_load: [f64; 3],
    azimuth: [f64; MAX_THRUSTERS],
    lost_thrusters: u32,
    n_thrusters: u32,
}

#[repr(C)]
pub struct Output {
    tau: [f64; 3],
    thruster_commands: u32,
    reserved: u32,
    thrust: [f64; MAX_THRUSTERS],
    azimuth: [f64; MAX_THRUSTERS],
}

/// One realisation's state.
struct Pd {
    p: [f64; 3],
    d: [f64; 3],
    i: [f64; 3],
    bound: [f64; 3],
    integral: [f64; 3],
    dt: f64,
}

/// Write `msg` into the caller's buffer of `len` bytes, NUL-terminated.
unsafe fn say(error: *mut c_char, len: usize, msg: &str) {
    let n = msg.len().min(len.saturating_sub(1));
    std::ptr::copy_nonoverlapping(msg.as_ptr() as *const c_char, error, n);
    *error.add(n) = 0;
}

#[no_mangle]
pub extern "C" fn dpmc_controller_abi_version() -> u32 {
    ABI_VERSION
}

/// # Safety
/// `setup` and `error` as include/dpmc_controller.h says.
#[no_mangle]
pub unsafe extern "C" fn dpmc_controller_create(setup: *const Setup, error: *mut c_char, len: usize) -> *mut c_void {
    let s = &*setup;
    let mut p_scale = 1.0;
    for k in 0..s.n_parameters as usize {
        let name = CStr::from_ptr(*s.parameter_names.add(k));
        if name.to_bytes() == b"p_scale" {
            p_scale = *s.parameter_values.add(k);
        } else {
            say(error, len, &format!("unknown parameter `{}` (this controller takes p_scale)", name.to_string_lossy()));
            return std::ptr::null_mut();
        }
    }
    let bound: [f64; 3] = std::array::from_fn(|k| if s.i[k] > 0.0 { s.integral_limit[k] / s.i[k] } else { 0.0 });
    let pd = Pd {
        p: std::array::from_fn(|k| s.p[k] * p_scale),
        d: s.d,
        i: s.i,
        bound,
        // Integral action starts holding the expected mean load.
        integral: std::array::from_fn(|k| {
            if s.i[k] > 0.0 {
                (-s.steady_load[k] / s.i[k]).clamp(-bound[k], bound[k])
            } else {
                0.0
            }
        }),
        dt: s.dt_s,
    };
    Box::into_raw(Box::new(pd)) as *mut c_void
}

/// # Safety
/// `state` from `dpmc_controller_create`; `input` and `output` valid.
#[no_mangle]
pub unsafe extern "C" fn dpmc_controller_step(state: *mut c_void, input: *const Input, output: *mut Output) -> i32 {
    let pd = &mut *(state as *mut Pd);
    let (inp, out) = (&*input, &mut *output);
    for k in 0..3 {
        let e = inp.error_body[k];
        if pd.i[k] > 0.0 {
            pd.integral[k] = (pd.integral[k] + e * pd.dt).clamp(-pd.bound[k], pd.bound[k]);
        }
        out.tau[k] = pd.p[k] * e - pd.d[k] * inp.velocity_body[k] + pd.i[k] * pd.integral[k] - inp.wind_load[k];
    }
    0
}

/// # Safety
/// `state` from `dpmc_controller_create`, destroyed once.
#[no_mangle]
pub unsafe extern "C" fn dpmc_controller_destroy(state: *mut c_void) {
    drop(Box::from_raw(state as *mut Pd));
}
