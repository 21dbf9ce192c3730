//! The parameter layout the WGSL kernel receives: one set of `#[repr(C)]` bytemuck structs,
//! mirrored field for field by `shaders/sim.wgsl` (a test checks sizes and offsets against naga's
//! layout of the WGSL). Everything is packed into `vec4` slots so that std430 adds no padding.

use bytemuck::{Pod, Zeroable};

use crate::model::sim::Start;
use crate::model::thrusters::ThrustLoss;
use crate::model::{Condition, Holding, Settings, Vessel};

pub use crate::outcome::MAX_THRUSTERS;
pub const ZONES_PER_THRUSTER: usize = 4;
pub const PAIRS_PER_THRUSTER: usize = 7;
pub const WIND_TABLE: usize = 37;

type V4 = [f32; 4];

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuGlobals {
    pub n_wave: u32,
    pub n_gust: u32,
    pub steps_per_dispatch: u32,
    pub total_steps: u32,
    pub warm_steps: u32,
    pub n_realisations: u32,
    pub dt: f32,
    /// Squared exceedance radius (m^2) for `time_outside_radius`.
    pub exceedance_radius2: f32,
    /// 1: wave coefficients are per-condition factors times per-realisation amplitudes.
    pub factored: u32,
    pub pad0: u32,
    pub pad1: u32,
    pub pad2: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuCondition {
    pub m_inv: [V4; 3],
    pub added: [V4; 3],
    pub body: V4,
    pub damping: V4,
    pub wind_geom: V4,
    pub wind_cd: V4,
    pub wind: V4,
    pub current: V4,
    pub drag_a: V4,
    pub drag_b: V4,
    pub holding: [u32; 4],
    pub stiffness: V4,
    pub gain_d: V4,
    pub gain_i: V4,
    pub obs_phi: [V4; 19],
    pub obs_gamma: [V4; 4],
    pub obs_gain: [V4; 4],
    pub thr_a: [V4; MAX_THRUSTERS],
    pub thr_b: [V4; MAX_THRUSTERS],
    pub zones: [V4; MAX_THRUSTERS * ZONES_PER_THRUSTER],
    pub losses: V4,
    pub pairs: [V4; MAX_THRUSTERS * PAIRS_PER_THRUSTER],
    pub wind_table: [V4; WIND_TABLE],
    /// rho_air (kg/m^3), -, -, -.
    pub air: V4,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuState {
    pub eta: V4,
    pub nu: V4,
    pub obs: [V4; 4],
    pub integral: V4,
    pub rps: [V4; 2],
    pub azimuth: [V4; 2],
    /// Per accumulated quantity (`slot::FORCE`...): sum, compensation, sum of squares,
    /// compensation, of the value minus its shift.
    pub acc: [V4; slot::QUANTITIES],
    /// Per quantity, the value subtracted before accumulating (flat, 4 a slot).
    pub shift: [V4; 3],
    /// Running maxima, flat: `slot::MAX_FORCE`...
    pub maxima: [V4; 2],
    /// Per thruster i, flat: [2i] Kahan sum of commanded thrust / cap, [2i + 1] its compensation.
    pub thruster_utilisation: [V4; 4],
    /// Per thruster, flat: peak commanded thrust / cap over the record.
    pub thruster_peak: [V4; 2],
    pub rest: V4,
    /// Steps done, case slot in `conditions`, recorded steps, recorded steps outside the
    /// exceedance radius.
    pub counters: [u32; 4],
}

/// Named indices into `GpuState::acc` (accumulated quantities) and `GpuState::maxima`, shared
/// with the WGSL constants `Q_*` and `M_*` (a naga test checks they agree).
pub mod slot {
    /// Stationkeeping force X, Y, N (3 slots).
    pub const FORCE: usize = 0;
    /// Delivered thruster force X, Y, N (3 slots).
    pub const DELIVERED: usize = 3;
    pub const POSITION_X: usize = 6;
    pub const POSITION_Y: usize = 7;
    pub const HEADING: usize = 8;
    pub const ELEVATION: usize = 9;
    pub const POWER: usize = 10;
    pub const AZIMUTH_TRAVEL: usize = 11;
    pub const QUANTITIES: usize = 12;

    pub const MAX_FORCE: usize = 0;
    pub const MAX_RADIUS: usize = 1;
    pub const MAX_HEADING: usize = 2;
    pub const MAX_UTILISATION: usize = 3;
    pub const MAX_X: usize = 4;
    pub const MAX_Y: usize = 5;

    /// (WGSL constant, value) for the naga check.
    pub const WGSL_NAMES: [(&str, usize); 15] = [
        ("Q_FORCE", FORCE),
        ("Q_DELIVERED", DELIVERED),
        ("Q_POSITION_X", POSITION_X),
        ("Q_POSITION_Y", POSITION_Y),
        ("Q_HEADING", HEADING),
        ("Q_ELEVATION", ELEVATION),
        ("Q_POWER", POWER),
        ("Q_AZIMUTH_TRAVEL", AZIMUTH_TRAVEL),
        ("Q_QUANTITIES", QUANTITIES),
        ("M_FORCE", MAX_FORCE),
        ("M_RADIUS", MAX_RADIUS),
        ("M_HEADING", MAX_HEADING),
        ("M_UTILISATION", MAX_UTILISATION),
        ("M_X", MAX_X),
        ("M_Y", MAX_Y),
    ];
}

/// The kernel's bind group 0, by slot: the WGSL variable bound at each index (a naga test checks
/// the shader binds these names at these slots).
pub const BINDINGS: [&str; 9] = [
    "g",
    "conditions",
    "wave_inc",
    "wave_coef",
    "gust_inc",
    "gust_coef",
    "states",
    "wave_amp",
    "wave_base",
];

fn v4(a: [f64; 4]) -> V4 {
    a.map(|x| x as f32)
}

fn set_flat(slots: &mut [V4], i: usize, v: f64) {
    slots[i / 4][i % 4] = v as f32;
}

/// Why a condition cannot go to the GPU kernel (it can still run on the CPU).
pub fn unsupported(vessel: &Vessel, cond: &Condition) -> Option<String> {
    if vessel.wind.table.as_ref().is_some_and(|t| t.angle.len() > WIND_TABLE) {
        return Some(format!("a wind table of more than {WIND_TABLE} angles"));
    }
    if vessel.thrusters.len() > MAX_THRUSTERS {
        return Some(format!(
            "{} thrusters (the kernel takes at most {MAX_THRUSTERS})",
            vessel.thrusters.len()
        ));
    }
    if let Holding::Dp(d) = &cond.holding {
        for i in 0..vessel.thrusters.len() {
            let n = d.allocator.keepouts().iter().filter(|k| k.thruster == i).count();
            if n > ZONES_PER_THRUSTER {
                return Some(format!(
                    "thruster {i} has {n} keep-out zones (at most {ZONES_PER_THRUSTER})"
                ));
            }
        }
    }
    None
}

/// The kernel's copy of a condition (vessel, environment loads, holding system).
pub fn condition(vessel: &Vessel, cond: &Condition, start: &Start) -> GpuCondition {
    let mut c = GpuCondition::zeroed();
    let m_inv = crate::model::sim::inverse3(vessel.mass_matrix());
    for r in 0..3 {
        c.m_inv[r] = v4([m_inv[r][0], m_inv[r][1], m_inv[r][2], 0.0]);
        c.added[r] = v4([
            vessel.added_mass[r][0],
            vessel.added_mass[r][1],
            vessel.added_mass[r][2],
            0.0,
        ]);
    }
    c.body = v4([
        vessel.mass,
        vessel.inertia_z,
        vessel.measurement_point[0],
        vessel.measurement_point[1],
    ]);
    c.damping = v4([
        vessel.linear_damping[0],
        vessel.linear_damping[1],
        vessel.linear_damping[2],
        0.0,
    ]);
    let w = &vessel.wind;
    c.wind_geom = v4([w.frontal_area, w.lateral_area, w.length_overall, w.lateral_centroid]);
    c.wind_cd = v4([w.cd_transverse, w.cd_longitudinal_bow, w.cd_longitudinal_stern, w.delta]);
    let table = w.table.as_ref().map_or(0, |t| t.angle.len());
    if let Some(t) = &w.table {
        for k in 0..table {
            c.wind_table[k] = v4([t.angle[k], t.cx[k], t.cy[k], t.cn[k]]);
        }
    }
    if let Some(wd) = &cond.wind {
        c.wind = v4([wd.speed, wd.direction, 1.0, table as f64]);
    }
    c.air = v4([vessel.rho_air, 0.0, 0.0, 0.0]);
    if let Some(cu) = &cond.current {
        c.current = v4([cu.speed, cu.direction, 1.0, 0.0]);
    }
    let d = &vessel.current_drag;
    c.drag_a = v4([d.rho, d.viscosity, d.length, d.draft]);
    c.drag_b = v4([d.wetted_surface, d.form_factor, d.cross_flow_cd, 0.0]);
    let n = vessel.thrusters.len();
    c.holding = [0, 0, n as u32, 0];
    c.losses = [1.0, 1.0, 0.0, 0.0];
    match &cond.holding {
        Holding::Mooring { stiffness } => {
            c.stiffness = v4([stiffness[0], stiffness[1], stiffness[2], 0.0]);
        }
        Holding::Dp(dp) => {
            c.holding[0] = 1;
            c.holding[1] = dp.wind_feedforward as u32;
            c.stiffness = v4([dp.gains.p[0], dp.gains.p[1], dp.gains.p[2], 0.0]);
            c.gain_d = v4([dp.gains.d[0], dp.gains.d[1], dp.gains.d[2], 0.0]);
            c.gain_i = v4([dp.gains.i[0], dp.gains.i[1], dp.gains.i[2], 0.0]);
            let filters = start.filters.as_ref().expect("DP start has filters");
            for (a, f) in filters.iter().enumerate() {
                let (phi, gamma, gain) = f.matrices();
                for i in 0..5 {
                    for j in 0..5 {
                        set_flat(&mut c.obs_phi, a * 25 + i * 5 + j, phi[i][j]);
                    }
                    set_flat(&mut c.obs_gamma, a * 5 + i, gamma[i]);
                    set_flat(&mut c.obs_gain, a * 5 + i, gain[i]);
                }
            }
            for (i, t) in vessel.thrusters.iter().enumerate() {
                let zones: Vec<_> = dp.allocator.keepouts().iter().filter(|k| k.thruster == i).collect();
                for (k, z) in zones.iter().enumerate() {
                    c.zones[i * ZONES_PER_THRUSTER + k] = v4([z.centre, z.half_width, 0.0, 0.0]);
                }
                let mut pairs = 0;
                for loss in &dp.losses {
                    match loss {
                        ThrustLoss::UniformEfficiency { efficiency } => c.losses[0] = *efficiency as f32,
                        ThrustLoss::ThrusterHull { efficiency } => c.losses[1] = *efficiency as f32,
                        ThrustLoss::ThrusterInteraction { pairs: ps } => {
                            c.losses[2] = 1.0;
                            for p in ps.iter().filter(|p| p.downstream == i) {
                                c.pairs[i * PAIRS_PER_THRUSTER + pairs] =
                                    v4([p.upstream as f64, p.bearing, p.axial_factor, 0.0]);
                                pairs += 1;
                            }
                        }
                    }
                }
                c.thr_a[i] = v4([t.x, t.y, t.bollard_k, t.max_thrust]);
                c.thr_b[i] = v4([t.rpm_time_constant, t.azimuth_rate, zones.len() as f64, pairs as f64]);
            }
        }
    }
    c
}

/// The initial state of one realisation.
pub fn state(start: &Start, vessel: &Vessel, condition: u32, dp: bool) -> GpuState {
    let mut s = GpuState::zeroed();
    s.eta = v4([start.eta[0], start.eta[1], start.eta[2], 0.0]);
    for (a, o) in start.observer.iter().enumerate() {
        for i in 0..5 {
            set_flat(&mut s.obs, a * 5 + i, o.x[i]);
        }
    }
    s.integral = v4([start.integral[0], start.integral[1], start.integral[2], 0.0]);
    for i in 0..start.thrusters.rps.len() {
        set_flat(&mut s.rps, i, start.thrusters.rps[i]);
        set_flat(&mut s.azimuth, i, start.thrusters.azimuth[i]);
    }
    // Shift each accumulated quantity by a value near its mean (the equilibrium), so that
    // f32 sums of squares keep their precision.
    // Moorings deliver no thrust: that shift stays zero so the zero mean is exact.
    let m = start.mean_env;
    let d = if dp { m } else { [0.0; 3] };
    let mp = [start.observer[0].lf_position(), start.observer[1].lf_position()];
    // The power proxy is shifted by its value at the start (the thrusters settled on the mean
    // load).
    let power: f64 = if dp {
        vessel
            .thrusters
            .iter()
            .zip(&start.thrusters.rps)
            .map(|(t, n)| (t.bollard_k * n * n).powf(1.5))
            .sum()
    } else {
        0.0
    };
    let mut shifts = [0.0; slot::QUANTITIES];
    shifts[slot::FORCE..slot::FORCE + 3].copy_from_slice(&m);
    shifts[slot::DELIVERED..slot::DELIVERED + 3].copy_from_slice(&d);
    shifts[slot::POSITION_X] = mp[0];
    shifts[slot::POSITION_Y] = mp[1];
    shifts[slot::POWER] = power;
    for (q, v) in shifts.iter().enumerate() {
        set_flat(&mut s.shift, q, *v);
    }
    s.rest = v4([start.rest[0], start.rest[1], start.rest[2], 0.0]);
    s.counters = [0, condition, 0, 0];
    s
}

/// The kernel's globals for a batch.
pub fn globals(
    settings: &Settings,
    n_wave: usize,
    n_gust: usize,
    steps_per_dispatch: u32,
    n_realisations: usize,
    factored: bool,
) -> GpuGlobals {
    GpuGlobals {
        n_wave: n_wave as u32,
        n_gust: n_gust as u32,
        steps_per_dispatch,
        total_steps: (settings.warmup_steps() + settings.record_steps()) as u32,
        warm_steps: settings.warmup_steps() as u32,
        n_realisations: n_realisations as u32,
        dt: settings.dt as f32,
        exceedance_radius2: (settings.exceedance_radius * settings.exceedance_radius) as f32,
        factored: factored as u32,
        pad0: 0,
        pad1: 0,
        pad2: 0,
    }
}
