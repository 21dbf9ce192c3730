//! The statistics of one realisation ([`Outcome`]) and the ONE table of its columns
//! ([`columns`]): name, unit, meaning, how to read and write the value, and where the GPU kernel
//! accumulates it. The CSV writer, the resume parse-back, the GPU decode and the GPU parity test
//! all walk this table, so a new statistic is added here once (plus its accumulation in
//! `model::sim` and `shaders/sim.wgsl`). Units are the campaign's (model or full scale, SI).
//! See `docs/physics.md` section 8 for the definitions.

use std::sync::OnceLock;

use crate::model::MAX_THRUSTERS;

/// Statistics of one realisation over the recorded part of the record (after warm-up), in the
/// campaign's units. Forces follow the sign convention of the paper's tables: the environmental
/// load the holding system counters, body axes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outcome {
    /// Mean stationkeeping force: DP commanded force or mooring force, negated (N, N, N m).
    pub mean_force: [f64; 3],
    pub sd_force: [f64; 3],
    /// Mean delivered thruster force, negated (N, N, N m); zero for moorings.
    pub mean_delivered: [f64; 3],
    /// Largest horizontal stationkeeping force magnitude (N).
    pub max_force: f64,
    /// Mean and standard deviation of the measurement point position, LF + WF (m).
    pub mean_position: [f64; 2],
    pub sd_position_xy: [f64; 2],
    /// sqrt(var x + var y) of the measurement point (m).
    pub sd_position: f64,
    /// Watch circle: largest horizontal distance of the measurement point from the set point
    /// (DP) or rest position (moorings) (m).
    pub radius_max: f64,
    /// Largest |x| and |y| of the measurement point from the set point, earth axes (m).
    pub max_excursion: [f64; 2],
    /// Fraction of the recorded steps with the measurement point farther than
    /// `Settings::exceedance_radius` from the set point (-).
    pub time_outside_radius: f64,
    /// Heading mean, standard deviation and largest |heading| (deg).
    pub mean_heading_deg: f64,
    pub sd_heading_deg: f64,
    pub max_heading_deg: f64,
    /// Largest thruster load, commanded thrust / cap, over warm-up and record (-); zero for
    /// moorings.
    pub max_thrust_utilisation: f64,
    /// Per thruster, commanded thrust / cap: mean and peak over the record (-); zero for
    /// moorings and for thrusters the vessel does not have.
    pub thruster_mean_utilisation: [f64; MAX_THRUSTERS],
    pub thruster_peak_utilisation: [f64; MAX_THRUSTERS],
    /// Mean power proxy: sum over thrusters of the bollard thrust k n^2 to the power 1.5
    /// (N^1.5; shaft power goes as n^3, docs/physics.md section 8).
    pub mean_power_proxy: f64,
    /// Total azimuth travel: sum over thrusters and recorded steps of |delta azimuth| (deg).
    pub azimuth_travel_deg: f64,
    /// Hs of the realised sea, 4 sqrt(sum a_i^2 / 2) (m), and of the recorded elevation at the
    /// WAMIT origin, 4 sd(eta) (m).
    pub hs_components: f64,
    pub hs_record: f64,
    /// Time (s from the start of warm-up) at which the state stopped being finite or left
    /// [`DIVERGED_POSITION_M`] / [`DIVERGED_HEADING_RAD`]; the realisation then stops and every
    /// statistic is NaN. `None` for a realisation that ran through, and where the time is not
    /// tracked (GPU path, rows read back from disk): [`Outcome::is_finite`] is the test.
    pub diverged_at_s: Option<f64>,
    /// A thruster failure during the record (`model::ThrusterFailure`): its time (s from the
    /// start; 0 without one), and over the observed time after it (`ThrusterFailure::observe`)
    /// the largest radius of the measurement point (m) and the recovery time, from the failure to
    /// the end of the last observed step outside the exceedance radius (s; 0 if it never leaves,
    /// the whole observed time if it never returns).
    pub failure_time_s: f64,
    pub radius_max_after_failure: f64,
    pub recovery_time_s: f64,
}

/// A low-frequency position beyond this from the origin means the simulation has diverged (m;
/// any campaign scale: a watch circle of 10 km is no stationkeeping result).
pub const DIVERGED_POSITION_M: f64 = 1.0e4;
/// A heading beyond this means divergence (rad, about 160 turns).
pub const DIVERGED_HEADING_RAD: f64 = 1.0e3;

impl Outcome {
    /// The outcome of a realisation that diverged at `t` seconds: every statistic NaN.
    pub fn diverged(t: f64) -> Self {
        let mut o = Outcome::default();
        for c in columns().iter().filter(|c| c.is_stored()) {
            c.set(&mut o, f64::NAN);
        }
        o.diverged_at_s = Some(t);
        o
    }

    /// Every stored statistic is finite: false for a diverged realisation on either backend.
    pub fn is_finite(&self) -> bool {
        self.diverged_at_s.is_none() && columns().iter().all(|c| c.get(self).is_finite())
    }
}

/// What a column measures, for tolerances and formatting.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    Force,
    Position,
    Angle,
    Fraction,
    Power,
    Wave,
    /// A time (s).
    Time,
}

/// How a column's value is read from (and, unless derived, written to) an [`Outcome`].
#[derive(Clone, Copy)]
pub enum Access {
    Field {
        get: fn(&Outcome) -> f64,
        set: fn(&mut Outcome, f64),
    },
    /// Computed from other fields; not stored (skipped when parsing back).
    Derived(fn(&Outcome) -> f64),
    ThrusterMean(usize),
    ThrusterPeak(usize),
}

/// Where the GPU kernel keeps a column's value ([`slot`] names the indices).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GpuSource {
    /// Mean of accumulated quantity q.
    Mean(usize),
    /// Standard deviation of accumulated quantity q.
    Sd(usize),
    /// Sum of accumulated quantity q (unshifted).
    Sum(usize),
    /// 4 sd of accumulated quantity q (a significant wave height).
    FourSd(usize),
    /// Running maximum m.
    Max(usize),
    /// Steps outside the exceedance radius / recorded steps.
    OutsideFraction,
    ThrusterMean(usize),
    ThrusterPeak(usize),
    /// Computed on the host from the realisation's start (the drawn sea).
    Host,
    /// Computed from the other columns after they are decoded.
    FromOthers,
}

/// One column of `realisations.csv`.
pub struct Column {
    pub name: String,
    pub unit: &'static str,
    pub meaning: String,
    pub quantity: Quantity,
    pub access: Access,
    pub gpu: GpuSource,
    /// The thruster a per-thruster column belongs to (written only for vessels that have it).
    pub thruster: Option<usize>,
    /// A column of the transient after a thruster failure (written only for scenarios that
    /// have one).
    pub failure: bool,
}

impl Column {
    pub fn get(&self, o: &Outcome) -> f64 {
        match self.access {
            Access::Field { get, .. } => get(o),
            Access::Derived(f) => f(o),
            Access::ThrusterMean(i) => o.thruster_mean_utilisation[i],
            Access::ThrusterPeak(i) => o.thruster_peak_utilisation[i],
        }
    }

    /// Store a value; false for a derived column (nothing to store).
    pub fn set(&self, o: &mut Outcome, v: f64) -> bool {
        match self.access {
            Access::Field { set, .. } => set(o, v),
            Access::Derived(_) => return false,
            Access::ThrusterMean(i) => o.thruster_mean_utilisation[i] = v,
            Access::ThrusterPeak(i) => o.thruster_peak_utilisation[i] = v,
        }
        true
    }

    pub fn is_stored(&self) -> bool {
        !matches!(self.access, Access::Derived(_))
    }
}

/// Magnitude of the mean horizontal stationkeeping force (N).
pub fn mean_force_magnitude(o: &Outcome) -> f64 {
    o.mean_force[0].hypot(o.mean_force[1])
}

macro_rules! field {
    ($($path:tt)+) => {
        Access::Field { get: |o| o.$($path)+, set: |o, v| o.$($path)+ = v }
    };
}

fn scalar(name: &str, unit: &'static str, meaning: &str, quantity: Quantity, access: Access, gpu: GpuSource) -> Column {
    Column {
        name: name.into(),
        unit,
        meaning: meaning.into(),
        quantity,
        access,
        gpu,
        thruster: None,
        failure: false,
    }
}

/// Every per-realisation column, in `realisations.csv` order.
pub fn columns() -> &'static [Column] {
    static TABLE: OnceLock<Vec<Column>> = OnceLock::new();
    TABLE.get_or_init(build_table)
}

/// The column called `name`.
pub fn column(name: &str) -> Option<&'static Column> {
    columns().iter().find(|c| c.name == name)
}

fn build_table() -> Vec<Column> {
    use GpuSource::*;
    use Quantity::*;
    let mut t = vec![
        scalar(
            "mean_fx_n",
            "N",
            "mean surge stationkeeping force (environmental load countered)",
            Force,
            field!(mean_force[0]),
            Mean(slot::FORCE),
        ),
        scalar(
            "mean_fy_n",
            "N",
            "mean sway stationkeeping force",
            Force,
            field!(mean_force[1]),
            Mean(slot::FORCE + 1),
        ),
        scalar(
            "mean_mz_nm",
            "N m",
            "mean yaw stationkeeping moment",
            Force,
            field!(mean_force[2]),
            Mean(slot::FORCE + 2),
        ),
        scalar(
            "sd_fx_n",
            "N",
            "standard deviation of the surge stationkeeping force",
            Force,
            field!(sd_force[0]),
            Sd(slot::FORCE),
        ),
        scalar(
            "sd_fy_n",
            "N",
            "standard deviation of the sway stationkeeping force",
            Force,
            field!(sd_force[1]),
            Sd(slot::FORCE + 1),
        ),
        scalar(
            "sd_mz_nm",
            "N m",
            "standard deviation of the yaw stationkeeping moment",
            Force,
            field!(sd_force[2]),
            Sd(slot::FORCE + 2),
        ),
        scalar(
            "mean_fx_delivered_n",
            "N",
            "mean delivered thruster surge force, negated (0 for moorings)",
            Force,
            field!(mean_delivered[0]),
            Mean(slot::DELIVERED),
        ),
        scalar(
            "mean_fy_delivered_n",
            "N",
            "mean delivered thruster sway force, negated",
            Force,
            field!(mean_delivered[1]),
            Mean(slot::DELIVERED + 1),
        ),
        scalar(
            "mean_mz_delivered_nm",
            "N m",
            "mean delivered thruster yaw moment, negated",
            Force,
            field!(mean_delivered[2]),
            Mean(slot::DELIVERED + 2),
        ),
        scalar(
            "max_force_n",
            "N",
            "largest horizontal stationkeeping force magnitude",
            Force,
            field!(max_force),
            Max(slot::MAX_FORCE),
        ),
        scalar(
            "mean_x_m",
            "m",
            "mean x of the measurement point (earth axes, from the set point)",
            Position,
            field!(mean_position[0]),
            Mean(slot::POSITION_X),
        ),
        scalar(
            "mean_y_m",
            "m",
            "mean y of the measurement point",
            Position,
            field!(mean_position[1]),
            Mean(slot::POSITION_Y),
        ),
        scalar(
            "sd_x_m",
            "m",
            "standard deviation of x of the measurement point",
            Position,
            field!(sd_position_xy[0]),
            Sd(slot::POSITION_X),
        ),
        scalar(
            "sd_y_m",
            "m",
            "standard deviation of y of the measurement point",
            Position,
            field!(sd_position_xy[1]),
            Sd(slot::POSITION_Y),
        ),
        scalar(
            "sd_position_m",
            "m",
            "sqrt(var x + var y) of the measurement point",
            Position,
            field!(sd_position),
            FromOthers,
        ),
        scalar(
            "radius_max_m",
            "m",
            "watch circle: largest horizontal distance from the set point",
            Position,
            field!(radius_max),
            Max(slot::MAX_RADIUS),
        ),
        scalar(
            "sd_heading_deg",
            "deg",
            "heading standard deviation",
            Angle,
            field!(sd_heading_deg),
            Sd(slot::HEADING),
        ),
        scalar(
            "max_heading_deg",
            "deg",
            "largest |heading|",
            Angle,
            field!(max_heading_deg),
            Max(slot::MAX_HEADING),
        ),
        scalar(
            "max_thrust_utilisation",
            "-",
            "largest commanded thrust / cap of any thruster (warm-up included)",
            Fraction,
            field!(max_thrust_utilisation),
            Max(slot::MAX_UTILISATION),
        ),
        scalar(
            "hs_components_m",
            "m",
            "Hs of the drawn components, 4 sqrt(sum a^2 / 2)",
            Wave,
            field!(hs_components),
            Host,
        ),
        scalar(
            "hs_record_m",
            "m",
            "Hs of the recorded elevation, 4 sd(eta)",
            Wave,
            field!(hs_record),
            FourSd(slot::ELEVATION),
        ),
        scalar(
            "mean_force_n",
            "N",
            "magnitude of the mean horizontal stationkeeping force",
            Force,
            Access::Derived(mean_force_magnitude),
            FromOthers,
        ),
        scalar(
            "mean_heading_deg",
            "deg",
            "mean heading",
            Angle,
            field!(mean_heading_deg),
            Mean(slot::HEADING),
        ),
        scalar(
            "max_abs_x_m",
            "m",
            "largest |x| of the measurement point from the set point",
            Position,
            field!(max_excursion[0]),
            Max(slot::MAX_X),
        ),
        scalar(
            "max_abs_y_m",
            "m",
            "largest |y| of the measurement point from the set point",
            Position,
            field!(max_excursion[1]),
            Max(slot::MAX_Y),
        ),
        scalar(
            "time_outside_radius",
            "-",
            "fraction of the record outside the exceedance radius",
            Fraction,
            field!(time_outside_radius),
            OutsideFraction,
        ),
        scalar(
            "mean_power_proxy",
            "N^1.5",
            "mean over the record of the sum over thrusters of (k n^2)^1.5",
            Power,
            field!(mean_power_proxy),
            Mean(slot::POWER),
        ),
        scalar(
            "azimuth_travel_deg",
            "deg",
            "total azimuth travel of all thrusters over the record",
            Angle,
            field!(azimuth_travel_deg),
            Sum(slot::AZIMUTH_TRAVEL),
        ),
    ];
    for i in 0..MAX_THRUSTERS {
        t.push(Column {
            name: format!("thruster{}_mean_utilisation", i + 1),
            unit: "-",
            meaning: format!("mean commanded thrust / cap of thruster {} over the record", i + 1),
            quantity: Fraction,
            access: Access::ThrusterMean(i),
            gpu: ThrusterMean(i),
            thruster: Some(i),
            failure: false,
        });
        t.push(Column {
            name: format!("thruster{}_peak_utilisation", i + 1),
            unit: "-",
            meaning: format!("peak commanded thrust / cap of thruster {} over the record", i + 1),
            quantity: Fraction,
            access: Access::ThrusterPeak(i),
            gpu: ThrusterPeak(i),
            thruster: Some(i),
            failure: false,
        });
    }
    let transient = [
        scalar(
            "failure_time_s",
            "s",
            "time of the thruster failure from the start of the simulation (0: none)",
            Time,
            field!(failure_time_s),
            Host,
        ),
        scalar(
            "radius_max_after_failure_m",
            "m",
            "largest horizontal distance of the measurement point from the set point in the observed time after the failure",
            Position,
            field!(radius_max_after_failure),
            Max(slot::MAX_AFTER_FAILURE),
        ),
        scalar(
            "recovery_time_s",
            "s",
            "from the failure to the end of the last observed step outside the exceedance radius (0: never outside)",
            Time,
            field!(recovery_time_s),
            Max(slot::MAX_RECOVERY),
        ),
    ];
    t.extend(transient.into_iter().map(|c| Column { failure: true, ..c }));
    t
}

/// The columns written for vessels with at most `thrusters` thrusters (the failure transient's
/// included).
pub fn columns_for(thrusters: usize) -> impl Iterator<Item = &'static Column> {
    columns()
        .iter()
        .filter(move |c| c.thruster.is_none_or(|i| i < thrusters))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_stored_columns_round_trip() {
        let mut names: Vec<&str> = columns().iter().map(|c| c.name.as_str()).collect();
        names.sort();
        let n = names.len();
        names.dedup();
        assert_eq!(names.len(), n, "duplicate column names");
        // Writing distinct values through every stored column and reading them back recovers
        // each one, so no two columns alias a field.
        let mut o = Outcome::default();
        for (k, c) in columns().iter().enumerate() {
            c.set(&mut o, k as f64 + 0.5);
        }
        for (k, c) in columns().iter().enumerate().filter(|(_, c)| c.is_stored()) {
            assert_eq!(c.get(&o), k as f64 + 0.5, "{}", c.name);
        }
        assert_eq!(column("mean_force_n").unwrap().get(&o), 0.5f64.hypot(1.5));
    }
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
    /// The largest radius after a thruster failure, and the recovery time (s).
    pub const MAX_AFTER_FAILURE: usize = 6;
    pub const MAX_RECOVERY: usize = 7;

    /// (WGSL constant, value) for the naga check.
    pub const WGSL_NAMES: [(&str, usize); 17] = [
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
        ("M_AFTER_FAILURE", MAX_AFTER_FAILURE),
        ("M_RECOVERY", MAX_RECOVERY),
    ];
}
