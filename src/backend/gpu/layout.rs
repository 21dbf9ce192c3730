//! The parameter layout the WGSL kernel receives: one set of `#[repr(C)]` bytemuck structs,
//! mirrored field for field by `shaders/sim.wgsl` (a test checks sizes and offsets against naga's
//! layout of the WGSL). Everything is packed into `vec4` slots so that std430 adds no padding.

use bytemuck::{Pod, Zeroable};

use crate::model::sim::Start;
use crate::model::thrusters::ThrustLoss;
use crate::model::{Condition, Holding, Settings, Vessel};

pub use crate::model::MAX_THRUSTERS;
use crate::outcome::slot;
pub const ZONES_PER_THRUSTER: usize = 4;
pub const PAIRS_PER_THRUSTER: usize = 7;
pub const WIND_TABLE: usize = 37;

type V4 = [f32; 4];

/// The WGSL name of a field's type: `f32`, `u32`, `vec4<f32>` for `[f32; 4]`, `vec4<u32>` for
/// `[u32; 4]`, `array<T, N>` for other arrays, and a struct's own name.
pub trait Wgsl {
    fn wgsl() -> String;
}

/// How an array of this element type is written in WGSL.
pub trait WgslElement {
    fn array_of(n: usize) -> String;
}

impl Wgsl for f32 {
    fn wgsl() -> String {
        "f32".into()
    }
}

impl Wgsl for u32 {
    fn wgsl() -> String {
        "u32".into()
    }
}

impl WgslElement for f32 {
    fn array_of(n: usize) -> String {
        if n == 4 {
            "vec4<f32>".into()
        } else {
            format!("array<f32, {n}>")
        }
    }
}

impl WgslElement for u32 {
    fn array_of(n: usize) -> String {
        if n == 4 {
            "vec4<u32>".into()
        } else {
            format!("array<u32, {n}>")
        }
    }
}

impl<T: WgslElement, const N: usize> Wgsl for [T; N] {
    fn wgsl() -> String {
        T::array_of(N)
    }
}

impl<T: WgslElement, const N: usize> WgslElement for [T; N] {
    fn array_of(n: usize) -> String {
        format!("array<{}, {n}>", <[T; N]>::wgsl())
    }
}

/// A kernel struct's WGSL name: its Rust name, or the one after `as`.
macro_rules! wgsl_name {
    ($name:ident) => {
        stringify!($name)
    };
    ($name:ident, $wgsl:ident) => {
        stringify!($wgsl)
    };
}

/// The kernel's structs, defined once: each is a `#[repr(C)]` bytemuck struct here and a WGSL
/// struct of the same name, fields and field comments (units) in the header that
/// [`wgsl_header`] generates and `gpu::sim_source` prepends to `shaders/sim.wgsl`. The naga
/// tests check the generated layout's sizes and offsets against these structs.
macro_rules! gpu_structs {
    ($($(#[$m:meta])* pub struct $name:ident $(as $wgsl:ident)? { $($(#[doc = $doc:literal])* pub $field:ident: $ty:ty,)* })*) => {
        $(
            $(#[$m])*
            #[repr(C)]
            pub struct $name { $($(#[doc = $doc])* pub $field: $ty,)* }

            impl Wgsl for $name {
                fn wgsl() -> String {
                    wgsl_name!($name $(, $wgsl)?).into()
                }
            }

            impl WgslElement for $name {
                fn array_of(n: usize) -> String {
                    format!("array<{}, {n}>", wgsl_name!($name $(, $wgsl)?))
                }
            }
        )*

        /// The WGSL declarations of every kernel struct, in dependency order.
        fn wgsl_structs() -> String {
            let mut out = String::new();
            $(
                out += &format!("struct {} {{\n", wgsl_name!($name $(, $wgsl)?));
                $(
                    let doc: Vec<&str> = vec![$($doc.trim()),*];
                    let decl = format!("    {}: {},", stringify!($field), <$ty as Wgsl>::wgsl());
                    if doc.is_empty() {
                        out += &format!("{decl}\n");
                    } else {
                        out += &format!("{decl:<36} // {}\n", doc.join(" "));
                    }
                )*
                out += "}\n\n";
            )*
            out
        }
    };
}

gpu_structs! {
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuGlobals as Globals {
        pub steps_per_dispatch: u32,
        pub total_steps: u32,
        pub warm_steps: u32,
        pub n_realisations: u32,
        /// time step (s)
        pub dt: f32,
        /// squared exceedance radius (m^2) for `time_outside_radius`
        pub exceedance_radius2: f32,
        pub pad0: u32,
        pub pad1: u32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct Body {
        /// rigid-body mass (kg)
        pub mass: f32,
        /// yaw inertia about the CG (kg m^2)
        pub inertia_z: f32,
        /// measurement point relative to the CG (m)
        pub mp_x: f32,
        pub mp_y: f32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct WindGeometry {
        /// A_F (m^2)
        pub frontal_area: f32,
        /// A_L (m^2)
        pub lateral_area: f32,
        /// L_oa (m)
        pub length_overall: f32,
        /// s_L (m)
        pub lateral_centroid: f32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct WindDrag {
        /// Blendermann CDt, CDl bow, CDl stern, delta (-)
        pub cd_transverse: f32,
        pub cd_longitudinal_bow: f32,
        pub cd_longitudinal_stern: f32,
        pub delta: f32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct WindCase {
        /// mean speed (m/s)
        pub speed: f32,
        /// coming from (rad)
        pub direction: f32,
        /// 1: the case has wind
        pub present: f32,
        /// wind-table angles (0: Blendermann)
        pub table_entries: f32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct CurrentCase {
        /// (m/s)
        pub speed: f32,
        /// coming from (rad)
        pub direction: f32,
        /// 1: the case has current
        pub present: f32,
        pub pad: f32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct HullDrag {
        /// water density (kg/m^3)
        pub rho: f32,
        /// kinematic viscosity (m^2/s)
        pub viscosity: f32,
        /// waterline length (m)
        pub length: f32,
        /// (m)
        pub draft: f32,
        /// (m^2)
        pub wetted_surface: f32,
        /// ITTC (1 + k) - 1
        pub form_factor: f32,
        /// cross-flow drag coefficient
        pub cross_flow_cd: f32,
        pub pad: f32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct HoldingCase {
        /// 0 mooring, 1 DP
        pub dp: u32,
        pub wind_feedforward: u32,
        /// number of thrusters
        pub thrusters: u32,
        /// 1: thrust x max(0, cos(azimuth error)) while slewing (`SlewPolicy::ReduceThrust`)
        pub slew_reduce: u32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct ThrusterParams {
        /// position relative to the CG (m)
        pub x: f32,
        pub y: f32,
        /// T = k n^2 (N / rps^2)
        pub bollard_k: f32,
        /// cap (N)
        pub max_thrust: f32,
        /// (s)
        pub rpm_time_constant: f32,
        /// (rad/s)
        pub azimuth_rate: f32,
        /// keep-out zones of this thruster
        pub zones: f32,
        /// interaction pairs with this thruster downstream
        pub pairs: f32,
        /// propeller diameter D (m)
        pub diameter: f32,
        pub pad0: f32,
        pub pad1: f32,
        pub pad2: f32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct Zone {
        /// keep-out zone centre and half width (rad)
        pub centre: f32,
        pub half_width: f32,
        pub pad0: f32,
        pub pad1: f32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct Pair {
        /// index of the upstream thruster
        pub upstream: f32,
        /// bearing of this thruster from it (rad)
        pub bearing: f32,
        /// Dang & Laheij t on the race axis
        pub axial_factor: f32,
        pub pad: f32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct Losses {
        pub uniform_efficiency: f32,
        pub hull_efficiency: f32,
        /// 1: thruster-thruster interaction on
        pub interaction: f32,
        /// K_T ~ K_T0 (1 - kt_slope J); 0: no inflow loss
        pub inflow_kt_slope: f32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct Air {
        /// air density (kg/m^3)
        pub rho: f32,
        pub pad0: f32,
        pub pad1: f32,
        pub pad2: f32,
    }

    #[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
    pub struct Sensor {
        /// bias of the DP's heading sensor (rad)
        pub heading_offset: f32,
        /// measurement-to-thrust delay in steps (at most MAX_DELAY_STEPS)
        pub delay_steps: f32,
        /// 1: the controller sees the true LF state (DpSystem::ideal_observer)
        pub ideal_observer: f32,
        pub pad2: f32,
    }

    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuCondition as Condition {
        /// (M_RB + A)^-1 rows
        pub m_inv: [V4; 3],
        /// added mass rows
        pub added: [V4; 3],
        pub body: Body,
        /// linear damping surge, sway, yaw
        pub damping: V4,
        pub wind_geom: WindGeometry,
        pub wind_cd: WindDrag,
        pub wind: WindCase,
        pub current: CurrentCase,
        pub drag: HullDrag,
        pub holding: HoldingCase,
        /// mooring K or DP P gains, per axis
        pub stiffness: V4,
        /// DP D and I gains, per axis
        pub gain_d: V4,
        pub gain_i: V4,
        /// bound on the integral state per axis (anti-windup limit / I gain; 0 without I)
        pub integral_bound: V4,
        /// observer transition [axis][row][col] flat, 3 x 5 x 5
        pub obs_phi: [V4; 19],
        /// observer input and Kalman gain [axis][row] flat, 3 x 5
        pub obs_gamma: [V4; 4],
        pub obs_gain: [V4; 4],
        pub thrusters: [ThrusterParams; MAX_THRUSTERS],
        /// [thruster][k]
        pub zones: [Zone; MAX_THRUSTERS * ZONES_PER_THRUSTER],
        pub losses: Losses,
        /// [downstream][k]
        pub pairs: [Pair; MAX_THRUSTERS * PAIRS_PER_THRUSTER],
        /// angle (rad), CX, CY, CN
        pub wind_table: [V4; WIND_TABLE],
        pub air: Air,
        pub sensor: Sensor,
    }

    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuState as State {
        /// CG position and heading (earth frame; m, m, rad)
        pub eta: V4,
        /// body velocities (m/s, m/s, rad/s)
        pub nu: V4,
        /// observer states [axis][state] flat, 3 x 5
        pub obs: [V4; 4],
        pub integral: V4,
        pub rps: [V4; 2],
        pub azimuth: [V4; 2],
        /// per quantity Q_*: sum, compensation, sum of squares, compensation (of the value minus its shift)
        pub acc: [V4; slot::QUANTITIES],
        /// per quantity: value subtracted before accumulating (flat, 4 a slot)
        pub shift: [V4; 3],
        /// running maxima M_* (flat)
        pub maxima: [V4; 2],
        /// per thruster i, flat: [2i] Kahan sum of commanded thrust / cap, [2i + 1] its compensation
        pub thruster_utilisation: [V4; 4],
        /// per thruster, flat: peak commanded thrust / cap over the record
        pub thruster_peak: [V4; 2],
        /// rest position of the CG; w: the steps after a thruster failure over which its transient is measured
        pub rest: V4,
        /// step, case slot in `conditions`, recorded steps, recorded steps outside the exceedance radius
        pub counters: [u32; 4],
        /// x: bit i set = thruster i's next exact reversal turns negative (ThrusterState::reversal_negative); a thruster failure (FailureSteps): y its step, z the step the DP detects it (0xffffffff: none), w the failed thrusters' mask (bit i: thruster i)
        pub flags: [u32; 4],
        /// wave-drift damping [X, Y, N] x [u, v], flat row-major (Start::drift_damping)
        pub drift_damping: [V4; 2],
        /// ring buffer of the DP's measurements for a control delay (x, y, psi, -)
        pub delay: [V4; MAX_DELAY_STEPS + 1],
    }
}

/// The WGSL header of the kernel, generated from this module: the array sizes, the accumulator
/// and maximum slots (`outcome::slot`), and every kernel struct with its field comments.
pub fn wgsl_header() -> String {
    let mut out = String::from(
        "// Generated by src/backend/gpu/layout.rs (wgsl_header): the kernel's constants and structs.\n\n",
    );
    for (name, value) in [
        ("MAX_THRUSTERS", MAX_THRUSTERS),
        ("ZONES_PER_THRUSTER", ZONES_PER_THRUSTER),
        ("PAIRS_PER_THRUSTER", PAIRS_PER_THRUSTER),
        ("MAX_DELAY_STEPS", MAX_DELAY_STEPS),
    ]
    .into_iter()
    .chain(slot::WGSL_NAMES)
    {
        out += &format!("const {name}: u32 = {value}u;\n");
    }
    out += "\n";
    out + &wgsl_structs()
}

/// The longest measurement-to-thrust delay the kernel holds, in steps.
pub const MAX_DELAY_STEPS: usize = 63;

/// The kernel's bind group 0, by slot: the WGSL variable bound at each index (a naga test checks
/// the shader binds these names at these slots).
pub const BINDINGS: [&str; 4] = ["g", "conditions", "states", "series"];

fn v4(a: [f64; 4]) -> V4 {
    a.map(|x| x as f32)
}

fn set_flat(slots: &mut [V4], i: usize, v: f64) {
    slots[i / 4][i % 4] = v as f32;
}

/// Why a condition cannot go to the GPU kernel (it can still run on the CPU).
pub fn unsupported(vessel: &Vessel, cond: &Condition, dt: f64) -> Option<String> {
    if let Holding::Dp(d) = &cond.holding {
        if let Some(c) = &d.controller {
            return Some(format!(
                "its DP controller {} is a user's, which runs on the CPU only; use --backend cpu",
                c.law.describe()
            ));
        }
        let n = crate::model::sim::delay_steps(d.control_delay, dt);
        if n > MAX_DELAY_STEPS {
            return Some(format!(
                "a control delay of {n} steps (the kernel holds at most {MAX_DELAY_STEPS})"
            ));
        }
    }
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
pub fn condition(vessel: &Vessel, cond: &Condition, start: &Start, dt: f64) -> GpuCondition {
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
    c.body = Body {
        mass: vessel.mass as f32,
        inertia_z: vessel.inertia_z as f32,
        mp_x: vessel.measurement_point[0] as f32,
        mp_y: vessel.measurement_point[1] as f32,
    };
    c.damping = v4([
        vessel.linear_damping[0],
        vessel.linear_damping[1],
        vessel.linear_damping[2],
        0.0,
    ]);
    let w = &vessel.wind;
    c.wind_geom = WindGeometry {
        frontal_area: w.frontal_area as f32,
        lateral_area: w.lateral_area as f32,
        length_overall: w.length_overall as f32,
        lateral_centroid: w.lateral_centroid as f32,
    };
    c.wind_cd = WindDrag {
        cd_transverse: w.cd_transverse as f32,
        cd_longitudinal_bow: w.cd_longitudinal_bow as f32,
        cd_longitudinal_stern: w.cd_longitudinal_stern as f32,
        delta: w.delta as f32,
    };
    let table = w.table.as_ref().map_or(0, |t| t.angle.len());
    if let Some(t) = &w.table {
        for k in 0..table {
            c.wind_table[k] = v4([t.angle[k], t.cx[k], t.cy[k], t.cn[k]]);
        }
    }
    if let Some(wd) = &cond.wind {
        c.wind = WindCase {
            speed: wd.speed as f32,
            direction: wd.direction as f32,
            present: 1.0,
            table_entries: table as f32,
        };
    }
    c.air = Air {
        rho: vessel.rho_air as f32,
        ..Default::default()
    };
    if let Some(cu) = &cond.current {
        c.current = CurrentCase {
            speed: cu.speed as f32,
            direction: cu.direction as f32,
            present: 1.0,
            pad: 0.0,
        };
    }
    let d = &vessel.current_drag;
    c.drag = HullDrag {
        rho: d.rho as f32,
        viscosity: d.viscosity as f32,
        length: d.length as f32,
        draft: d.draft as f32,
        wetted_surface: d.wetted_surface as f32,
        form_factor: d.form_factor as f32,
        cross_flow_cd: d.cross_flow_cd as f32,
        pad: 0.0,
    };
    let n = vessel.thrusters.len();
    c.holding = HoldingCase {
        thrusters: n as u32,
        ..Default::default()
    };
    c.losses = Losses {
        uniform_efficiency: 1.0,
        hull_efficiency: 1.0,
        ..Default::default()
    };
    match &cond.holding {
        Holding::Mooring { stiffness } => {
            c.stiffness = v4([stiffness[0], stiffness[1], stiffness[2], 0.0]);
        }
        Holding::Dp(dp) => pack_dp(&mut c, vessel, dp, start, dt),
    }
    c
}

/// The DP part of a condition: sensor, gains, observer matrices, keep-out zones, losses and
/// interaction pairs per downstream thruster, and the thrusters.
fn pack_dp(c: &mut GpuCondition, vessel: &Vessel, dp: &crate::model::DpSystem, start: &Start, dt: f64) {
    c.holding.dp = 1;
    c.sensor.heading_offset = dp.heading_offset as f32;
    c.sensor.delay_steps = crate::model::sim::delay_steps(dp.control_delay, dt) as f32;
    c.sensor.ideal_observer = dp.ideal_observer as u32 as f32;
    c.holding.wind_feedforward = dp.wind_feedforward as u32;
    c.holding.slew_reduce = (dp.slew_policy == crate::model::thrusters::SlewPolicy::ReduceThrust) as u32;
    c.stiffness = v4([dp.gains.p[0], dp.gains.p[1], dp.gains.p[2], 0.0]);
    c.gain_d = v4([dp.gains.d[0], dp.gains.d[1], dp.gains.d[2], 0.0]);
    c.gain_i = v4([dp.gains.i[0], dp.gains.i[1], dp.gains.i[2], 0.0]);
    // An unbounded integral (no thruster limit given) as the largest f32, not infinity.
    let bound = |k: usize| dp.integral_bound(k).min(f32::MAX as f64);
    c.integral_bound = v4([bound(0), bound(1), bound(2), 0.0]);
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
            c.zones[i * ZONES_PER_THRUSTER + k] = Zone {
                centre: z.centre as f32,
                half_width: z.half_width as f32,
                ..Default::default()
            };
        }
        let mut pairs = 0;
        for loss in &dp.losses {
            match loss {
                ThrustLoss::UniformEfficiency { efficiency } => c.losses.uniform_efficiency = *efficiency as f32,
                ThrustLoss::ThrusterHull { efficiency } => c.losses.hull_efficiency = *efficiency as f32,
                ThrustLoss::Inflow { kt_slope } => c.losses.inflow_kt_slope = *kt_slope as f32,
                ThrustLoss::ThrusterInteraction { pairs: ps } => {
                    c.losses.interaction = 1.0;
                    for p in ps.iter().filter(|p| p.downstream == i) {
                        c.pairs[i * PAIRS_PER_THRUSTER + pairs] = Pair {
                            upstream: p.upstream as f32,
                            bearing: p.bearing as f32,
                            axial_factor: p.axial_factor as f32,
                            pad: 0.0,
                        };
                        pairs += 1;
                    }
                }
            }
        }
        c.thrusters[i] = ThrusterParams {
            x: t.x as f32,
            y: t.y as f32,
            bollard_k: t.bollard_k as f32,
            max_thrust: t.max_thrust as f32,
            rpm_time_constant: t.rpm_time_constant as f32,
            azimuth_rate: t.azimuth_rate as f32,
            zones: zones.len() as f32,
            pairs: pairs as f32,
            diameter: t.diameter as f32,
            ..Default::default()
        };
    }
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
    let observed = start.failure.map_or(0.0, |f| f.observed as f64);
    s.rest = v4([start.rest[0], start.rest[1], start.rest[2], observed]);
    s.counters = [0, condition, 0, 0];
    let w = start.drift_damping;
    s.drift_damping = [
        v4([w[0][0], w[0][1], w[1][0], w[1][1]]),
        v4([w[2][0], w[2][1], 0.0, 0.0]),
    ];
    let reversal = if start.thrusters.reversal_negative.len() == vessel.thrusters.len() {
        start.thrusters.reversal_negative.clone()
    } else {
        crate::model::thrusters::initial_reversal(&vessel.thrusters)
    };
    s.flags[0] = reversal
        .iter()
        .enumerate()
        .fold(0, |m, (i, &neg)| m | ((neg as u32) << i));
    let never = u32::MAX;
    s.flags[1..].copy_from_slice(&start.failure.map_or([never, never, 0], |f| {
        [
            f.step.min(never as u64) as u32,
            f.detected.min(never as u64) as u32,
            f.thrusters,
        ]
    }));
    s
}

/// The kernel's globals for a batch.
pub fn globals(settings: &Settings, steps_per_dispatch: u32, n_realisations: usize) -> GpuGlobals {
    GpuGlobals {
        steps_per_dispatch,
        total_steps: settings.total_steps() as u32,
        warm_steps: settings.warmup_steps() as u32,
        n_realisations: n_realisations as u32,
        dt: settings.dt as f32,
        exceedance_radius2: (settings.exceedance_radius * settings.exceedance_radius) as f32,
        pad0: 0,
        pad1: 0,
    }
}
