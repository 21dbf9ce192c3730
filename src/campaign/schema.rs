//! The file formats, as written by users: campaign files and vessel files (TOML). Every struct
//! rejects unknown keys, so a misspelt key is an error that names it.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::hydro::AddedMassLimit;
use crate::units::Froude;

/// The scale the numbers of a file are written at.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    Model,
    Full,
}

/// A campaign file.
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CampaignFile {
    pub campaign: CampaignSection,
    pub time: TimeSection,
    /// Path of the vessel file, relative to the campaign file.
    pub vessel: String,
    /// Holding methods: "dp" and/or "mooring_<name>" for a `[mooring.<name>]` of the vessel.
    pub methods: Vec<String>,
    /// Wave headings (deg, coming from, relative to the bow; 90 = from starboard).
    pub headings_deg: Vec<f64>,
    /// Gain sets of the vessel (or of this file's `[gains]`) to run for the `dp` method.
    #[serde(default = "default_gain_sets")]
    pub gain_sets: Vec<String>,
    /// Extra gain sets, as in the vessel file.
    #[serde(default)]
    pub gains: BTreeMap<String, GainSpec>,
    /// Default waves for every environment that has none of its own.
    pub waves: Option<WaveSpec>,
    #[serde(default)]
    pub dp: DpSpec,
    #[serde(rename = "environment")]
    pub environments: Vec<EnvironmentSpec>,
    /// The waves actually run where they differ from the environment's: e.g. a basin run
    /// measured at Hs 0.098 m instead of the nominal 0.092 m. Each override applies to the cases
    /// it matches (every filter given must match).
    #[serde(default, rename = "wave_override")]
    pub wave_overrides: Vec<WaveOverride>,
    /// Library effects applied to every case, as on the command line: "thrust_efficiency=0.93",
    /// "current.speed_mps=0.04" (`dpmc effects` lists them).
    #[serde(default)]
    pub effects: Vec<String>,
    /// The DP capability study of `dpmc capability` (ignored by `run`).
    pub capability: Option<crate::scenario::plan::CapabilitySpec>,
    /// A gain-tuning sweep: its points replace `gain_sets` (`crate::study::sweep`).
    pub sweep: Option<super::sweep::SweepSpec>,
}

/// Waves of the cases a filter matches.
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WaveOverride {
    pub method: Option<String>,
    pub heading_deg: Option<f64>,
    pub environment: Option<String>,
    pub hs_m: f64,
    pub tp_s: f64,
    /// A note on where the values come from (e.g. "Table 29, run DP_HS_001").
    pub source: Option<String>,
}

fn default_gain_sets() -> Vec<String> {
    vec!["dp".into()]
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CampaignSection {
    pub name: String,
    /// Campaign seed: keys every random number.
    pub seed: u64,
    /// Wave seeds per condition.
    pub seeds: u32,
    pub scale: Scale,
    /// Model scale factor lambda (used for full-scale outputs and scale conversions).
    pub lambda: f64,
    #[serde(default = "default_rho_model")]
    pub rho_water_model: f64,
    #[serde(default = "default_rho_full")]
    pub rho_water_full: f64,
    #[serde(default = "default_g")]
    pub g: f64,
    #[serde(default = "default_rho_air")]
    pub rho_air: f64,
    /// Refuse to expand to more realisations than this.
    #[serde(default = "default_max_realisations")]
    pub max_realisations: u64,
    /// Radius (m, full scale) for the `time_outside_radius` statistic; 5 m is DNV-ST-0111's
    /// excursion criterion.
    #[serde(default = "default_exceedance_radius")]
    pub exceedance_radius_fs_m: f64,
}

fn default_exceedance_radius() -> f64 {
    5.0
}

fn default_rho_model() -> f64 {
    1000.0
}
fn default_rho_full() -> f64 {
    1025.0
}
fn default_g() -> f64 {
    9.80665
}
fn default_rho_air() -> f64 {
    1.225
}
fn default_max_realisations() -> u64 {
    1_000_000
}

impl CampaignSection {
    /// The conversion from the campaign's scale to full scale (identity for a full-scale
    /// campaign): the one place the campaign's Froude factors are derived.
    pub fn to_full_scale(&self) -> Froude {
        match self.scale {
            Scale::Model => Froude {
                length: self.lambda,
                density: self.rho_water_full / self.rho_water_model,
            },
            Scale::Full => Froude::IDENTITY,
        }
    }
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TimeSection {
    /// Step = DP control period (s).
    pub dt_s: f64,
    /// Recorded duration (s).
    pub duration_s: f64,
    /// Simulated time discarded before statistics (s).
    #[serde(default)]
    pub warmup_s: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WaveSpec {
    pub hs_m: f64,
    pub tp_s: f64,
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// Optional cap on the number of wave components. Absent (the default): every frequency of
    /// the record's grid (dw = 2 pi / (N dt)) in the band is a component, thousands for a 3-hour
    /// record, which gives a real record's seed-to-seed scatter. Set: the band is split into this
    /// many blocks of grid bins and one bin per block is kept with the block's width (the old
    /// few-hundred-component sea: cheaper set-up, but several times too much scatter).
    pub components: Option<usize>,
    /// Wave-drift damping (Aranha's formula, docs/physics.md section 3), off by default.
    #[serde(default)]
    pub drift_damping: bool,
    /// Frequency range as multiples of the peak frequency.
    #[serde(default = "default_omega_min")]
    pub omega_min_factor: f64,
    #[serde(default = "default_omega_max")]
    pub omega_max_factor: f64,
    /// cos-2s spreading exponent; absent = long-crested.
    pub spreading_s: Option<f64>,
}

fn default_gamma() -> f64 {
    3.3
}
fn default_omega_min() -> f64 {
    0.6
}
fn default_omega_max() -> f64 {
    3.5
}

/// What a direction is measured from.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq, Default, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RelativeTo {
    /// Relative to the bow (fixed as the wave heading varies).
    #[default]
    Bow,
    /// Relative to the wave heading (turns with it: collinear or offset environments).
    Waves,
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentSpec {
    pub name: String,
    pub waves: Option<WaveSpec>,
    /// Set `no_waves = true` for calm water even when the campaign has default `[waves]`.
    #[serde(default)]
    pub no_waves: bool,
    pub wind: Option<WindSpec>,
    pub current: Option<CurrentSpec>,
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WindSpec {
    /// Label for the `wind` output column (default: "<speed>mps_<dir>deg").
    pub label: Option<String>,
    pub speed_mps: f64,
    pub direction_deg: f64,
    #[serde(default)]
    pub relative_to: RelativeTo,
    /// NPD gusts on the record's grid (false = steady wind, as the basin's fans).
    #[serde(default)]
    pub gusts: bool,
    /// Optional cap on the number of gust components (as `waves.components`); a positive value
    /// also switches gusts on.
    pub gust_components: Option<usize>,
    /// Reference height of the NPD spectrum, full scale (m).
    #[serde(default = "default_gust_height")]
    pub gust_height_fs_m: f64,
}

fn default_gust_height() -> f64 {
    10.0
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CurrentSpec {
    pub speed_mps: f64,
    pub direction_deg: f64,
    #[serde(default)]
    pub relative_to: RelativeTo,
}

/// DP options of a campaign: keep-out, feed-forward and the named thrust-loss effects (all off by
/// default, as in the paper's numerical model).
#[derive(Clone, Debug, Default, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DpSpec {
    /// Apply the vessel's keep-out zones in the allocation.
    #[serde(default)]
    pub keepout: bool,
    #[serde(default)]
    pub wind_feedforward: bool,
    #[serde(default)]
    pub losses: LossSpec,
    /// Observer HF frequency (rad/s at the campaign scale); default: the environment's wave peak,
    /// and in calm water 0.65 rad/s full scale converted to the campaign's scale.
    pub observer_hf_omega: Option<f64>,
    /// The observer's bias-force state (docs/physics.md section 6). Off: no bias state (as in the
    /// paper's filter); a steady load then makes the LF estimate lag the true position.
    /// Default: on.
    pub observer_bias: Option<bool>,
    /// What a thruster does while its azimuth slews toward the command: `reduce_thrust` (the
    /// default: thrust x max(0, cos of the remaining azimuth error), as azimuth DP systems do) or
    /// `full_thrust` (the commanded thrust throughout, as dpmc did before).
    #[serde(default)]
    pub slew_policy: SlewPolicy,
    /// `observer = "ideal"`: the controller sees the true LF state (a reference, not a real DP);
    /// `"kalman"` (the default): the Kalman filter's estimate of the measured position.
    #[serde(default)]
    pub observer: ObserverKind,
    /// A user's control law in place of the built-in PD(+I) (docs/controller.md): a shared
    /// library with dpmc's C ABI, on the CPU reference engine.
    pub controller: Option<ControllerSpec>,
}

/// `[dp] controller = { library = "...", config = "..." }`.
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// The shared library (`.so`, `.dylib` or `.dll`), relative to the campaign file.
    pub library: String,
    /// A file whose text the controller gets at its start (its own format), relative to the
    /// campaign file.
    pub config: Option<String>,
}

/// What the DP controller acts on.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ObserverKind {
    #[default]
    Kalman,
    Ideal,
}

pub use crate::model::thrusters::SlewPolicy;

/// Thrust-loss effects; a key present switches its effect on.
#[derive(Clone, Debug, Default, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LossSpec {
    /// Flat efficiency on every thruster (-).
    pub uniform_efficiency: Option<f64>,
    /// Thruster-hull interaction factor (-) (ABS: 0.97).
    pub thruster_hull: Option<f64>,
    /// Dang & Laheij thruster-thruster interaction.
    #[serde(default)]
    pub thruster_interaction: bool,
    /// Inflow loss: slope of K_T / K_T0 against the advance ratio J (-); typical open-water
    /// curves of ducted DP thrusters give 1-1.5.
    pub inflow_kt_slope: Option<f64>,
}

/// A gain set, with the paper's units (yaw per degree), at the vessel file's scale.
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GainSpec {
    pub p_surge_n_per_m: f64,
    pub d_surge_ns_per_m: f64,
    pub p_sway_n_per_m: f64,
    pub d_sway_ns_per_m: f64,
    pub p_yaw_nm_per_deg: f64,
    pub d_yaw_nms_per_deg: f64,
    #[serde(default)]
    pub i_surge_n_per_ms: f64,
    #[serde(default)]
    pub i_sway_n_per_ms: f64,
    #[serde(default)]
    pub i_yaw_nm_per_degs: f64,
    /// Parameters of a user's controller (`[dp] controller`), passed to it as written (not
    /// scaled); a sweep varies them as `controller.<name>`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub controller: BTreeMap<String, f64>,
}

/// A vessel file.
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct VesselFile {
    pub name: String,
    /// The scale this file's numbers are written at, and their water density.
    pub scale: Scale,
    pub rho_water: f64,
    pub hull: HullSpec,
    pub mass: MassSpec,
    pub hydro: HydroSpec,
    pub measurement_point: PointSpec,
    pub wind: WindCoefficientsSpec,
    #[serde(default)]
    pub current_drag: CurrentDragSpec,
    pub thrusters: ThrusterGroupSpec,
    #[serde(rename = "thruster")]
    pub thruster_list: Vec<ThrusterSpec>,
    pub keepout: Option<KeepOutSpec>,
    pub observer: ObserverSpec,
    #[serde(default)]
    pub gains: BTreeMap<String, GainSpec>,
    /// Gain sets tuned from targets (named like `[gains]`; `docs/physics.md` section 6).
    #[serde(default)]
    pub tuning: BTreeMap<String, TuningSpec>,
    #[serde(default)]
    pub mooring: BTreeMap<String, MooringSpec>,
    /// The redundancy groups (switchboards, engine rooms): what the worst-case failure design
    /// intent of DNV-ST-0111 loses at once.
    #[serde(default, rename = "redundancy_group")]
    pub redundancy_groups: Vec<RedundancyGroupSpec>,
}

/// One redundancy group: every thruster it feeds is lost when it fails.
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RedundancyGroupSpec {
    pub name: String,
    /// The ids of the thrusters it feeds (`[[thruster]] id`).
    pub thrusters: Vec<usize>,
    /// The power its generators can give its thrusters (W, at the file's scale); none: as much
    /// as they need at full thrust. Below their rated power it caps each of its thrusters'
    /// thrust (`campaign::vessel`, docs/physics.md section 8).
    #[serde(default)]
    pub available_power_w: Option<f64>,
}

/// A DP gain set from closed-loop targets per axis [surge, sway, yaw], at the vessel file's
/// scale: P = M w_n^2, D = 2 zeta w_n M - D_lin, I = P / T_i with M = M_RB + A(0) and
/// w_n = 2 pi / T_n (pole placement of the PD loop on the LF model; Fossen 2021, section 15.2;
/// Sorensen 2011, section 7.3).
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TuningSpec {
    /// Undamped natural periods of the closed loop T_n (s) [surge, sway, yaw].
    pub natural_period_s: [f64; 3],
    /// Relative damping zeta (-) [surge, sway, yaw].
    pub damping_ratio: [f64; 3],
    /// Integral times T_i (s) [surge, sway, yaw]; absent: no integral action.
    pub integral_time_s: Option<[f64; 3]>,
}

/// Positions along the hull are measured forward from the aft perpendicular (x_from_ap_m), y to
/// starboard, z down from the waterline.
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HullSpec {
    pub length_waterline_m: f64,
    pub length_overall_m: f64,
    pub beam_m: f64,
    pub draft_m: f64,
    pub wetted_surface_m2: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MassSpec {
    pub mass_kg: f64,
    pub lcg_from_ap_m: f64,
    /// Yaw radius of gyration (m).
    pub k_zz_m: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HydroSpec {
    /// WAMIT output folder, relative to the vessel file (this or `capytaine`).
    pub wamit_dir: Option<String>,
    pub wamit_stem: Option<String>,
    /// A Capytaine NetCDF dataset, relative to the vessel file (this or `wamit_dir`;
    /// docs/hydrodynamics.md).
    pub capytaine: Option<String>,
    /// A Capytaine-written `.8` file to take the mean drift from, when the dataset holds none.
    pub capytaine_drift: Option<String>,
    /// The database hull's length measured like `hull.length_waterline_m`, at its own scale (m).
    #[serde(alias = "wamit_length_m")]
    pub database_length_m: f64,
    /// WAMIT's ULEN (m); a Capytaine dataset is read with ULEN = 1 m.
    #[serde(default = "default_ulen")]
    pub wamit_ulen_m: f64,
    /// Where the database origin sits on the target hull (forward of the AP, at the waterline).
    #[serde(alias = "wamit_origin_from_ap_m")]
    pub database_origin_from_ap_m: f64,
    #[serde(default = "default_added_mass")]
    pub added_mass: AddedMassLimit,
    /// Low-frequency linear damping as time constants M_ii / D_ii (s) [surge, sway, yaw].
    pub damping_time_constants_s: [f64; 3],
    /// Factors on the database's mean and slow drift loads [surge, sway, yaw] (-), for a
    /// stand-in hull calibrated against measurements (default 1).
    pub drift_scale: Option<[f64; 3]>,
}

fn default_ulen() -> f64 {
    1.0
}
fn default_added_mass() -> AddedMassLimit {
    AddedMassLimit::ZeroFrequency
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    pub x_from_ap_m: f64,
    #[serde(default)]
    pub y_m: f64,
    #[serde(default)]
    pub z_m: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WindCoefficientsSpec {
    pub frontal_area_m2: f64,
    pub lateral_area_m2: f64,
    pub lateral_centroid_from_ap_m: f64,
    #[serde(default = "one")]
    pub cd_transverse: f64,
    #[serde(default = "cdl_bow")]
    pub cd_longitudinal_bow: f64,
    #[serde(default = "cdl_stern")]
    pub cd_longitudinal_stern: f64,
    #[serde(default = "delta")]
    pub delta: f64,
    /// A coefficient table (CX, CY, CN against the relative wind angle, 0-180 deg from
    /// starboard, CY < 0 pushing to port) used instead of Blendermann's formulas.
    pub table: Option<WindTableSpec>,
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WindTableSpec {
    pub angle_deg: Vec<f64>,
    pub cx: Vec<f64>,
    pub cy: Vec<f64>,
    pub cn: Vec<f64>,
}

fn one() -> f64 {
    1.0
}
fn cdl_bow() -> f64 {
    0.85
}
fn cdl_stern() -> f64 {
    0.925
}
fn delta() -> f64 {
    0.10
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CurrentDragSpec {
    #[serde(default = "cross_flow")]
    pub cross_flow_cd: f64,
    #[serde(default = "form_factor")]
    pub form_factor: f64,
}

impl Default for CurrentDragSpec {
    fn default() -> Self {
        Self {
            cross_flow_cd: cross_flow(),
            form_factor: form_factor(),
        }
    }
}

fn cross_flow() -> f64 {
    0.65
}
fn form_factor() -> f64 {
    0.2
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ThrusterGroupSpec {
    pub diameter_m: f64,
    pub max_thrust_n: f64,
    pub rpm_time_constant_s: f64,
    pub azimuth_rate_deg_per_s: f64,
    /// Shaft power at `max_thrust_n` (W, at the file's scale): the constant of the power proxy
    /// P = rated (T / T_max)^1.5. Needed only where a `[[redundancy_group]]` states its
    /// `available_power_w`.
    #[serde(default)]
    pub rated_power_w: Option<f64>,
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ThrusterSpec {
    pub id: usize,
    pub x_from_ap_m: f64,
    pub y_m: f64,
    /// T = k n^2 (N per rps^2).
    pub bollard_k: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KeepOutSpec {
    /// Thruster ids per group; no thruster may send its race into another of its group.
    pub groups: Vec<Vec<usize>>,
    pub half_width_deg: f64,
}

/// Observer tuning per axis [surge, sway, yaw] at the vessel file's scale.
#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ObserverSpec {
    pub hf_damping: f64,
    /// LF acceleration noise intensity (m s^-1.5; yaw rad s^-1.5). Absent: set per axis by the
    /// wave-filtering rule from `wave_leakage` (`docs/physics.md` section 6).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lf_noise: Option<[f64; 3]>,
    /// The design rule's bound on the wave-frequency motion the LF estimate passes, as an
    /// amplitude ratio at the wave peak (-); default 0.1. Only without `lf_noise`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wave_leakage: Option<f64>,
    /// HF noise intensity (m s^-1.5; yaw rad s^-1.5).
    pub hf_noise: [f64; 3],
    /// Measurement noise standard deviation (m; yaw rad).
    pub measurement_noise: [f64; 3],
    /// Bias-force noise intensity per unit mass (m s^-2.5; yaw rad s^-2.5).
    pub bias_noise: [f64; 3],
}

#[derive(Clone, Debug, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MooringSpec {
    pub surge_n_per_m: f64,
    pub sway_n_per_m: f64,
    pub yaw_nm_per_deg: f64,
}
