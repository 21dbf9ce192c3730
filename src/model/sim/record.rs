//! The running statistics of a realisation's recorded steps, and the outcome made of them.

use super::*;

/// Running sums of a scalar.
#[derive(Clone, Copy, Default)]
struct Moments {
    n: f64,
    sum: f64,
    sum2: f64,
}

impl Moments {
    fn add(&mut self, x: f64) {
        self.n += 1.0;
        self.sum += x;
        self.sum2 += x * x;
    }
    fn mean(&self) -> f64 {
        self.sum / self.n.max(1.0)
    }
    fn sd(&self) -> f64 {
        let m = self.mean();
        (self.sum2 / self.n.max(1.0) - m * m).max(0.0).sqrt()
    }
}

/// What [`Record::step`] accumulates: the recorded steps `n`; the sums and sums of squares of
/// -force X, Y, N, -delivered X, Y, N, position x, y, heading (deg) and elevation, in that
/// order; the maxima of |force|, radius, |heading| (deg), |x| and |y|; the steps outside the
/// exceedance radius.
pub(in crate::model) struct StepSums {
    pub n: f64,
    pub sum: [f64; 10],
    pub sum2: [f64; 10],
    pub max: [f64; 5],
    pub outside: u64,
}

/// The running statistics of the recorded steps (after warm-up); the lanes engine keeps one per
/// lane.
pub(in crate::model) struct Record {
    pub(in crate::model) recording: bool,
    fm: [Moments; 3],
    dm: [Moments; 3],
    pm: [Moments; 2],
    hm: Moments,
    em: Moments,
    power: Moments,
    util_sum: [f64; crate::model::MAX_THRUSTERS],
    outside: u64,
    r_out: f64,
    /// The failure step, the steps observed after it, and dt, for the transient statistics.
    pub(in crate::model) failure: Option<(u64, u64, f64)>,
    out: Outcome,
}

impl Record {
    pub(in crate::model) fn new(r_out: f64) -> Self {
        Self {
            recording: false,
            fm: Default::default(),
            dm: Default::default(),
            pm: Default::default(),
            hm: Moments::default(),
            em: Moments::default(),
            power: Moments::default(),
            util_sum: [0.0; crate::model::MAX_THRUSTERS],
            outside: 0,
            r_out,
            failure: None,
            out: Outcome::default(),
        }
    }

    /// Thruster `i`'s commanded utilisation (its peak over the whole record, warm-up included;
    /// mean and per-thruster peak over the recorded steps).
    pub(in crate::model) fn utilisation(&mut self, i: usize, u: f64) {
        self.out.max_thrust_utilisation = self.out.max_thrust_utilisation.max(u);
        if self.recording {
            self.util_sum[i] += u;
            self.out.thruster_peak_utilisation[i] = self.out.thruster_peak_utilisation[i].max(u);
        }
    }

    /// Azimuth travel since `before` (deg) and the power proxy sum (k n^2)^1.5.
    pub(in crate::model) fn thrusters(&mut self, thr: &ThrusterState, before: &[f64]) {
        if !self.recording {
            return;
        }
        let mut p = 0.0;
        for (i, b0) in before.iter().enumerate() {
            self.out.azimuth_travel_deg += wrap(thr.azimuth[i] - b0).abs().to_degrees();
            let b = thr.bollard(i);
            p += b * b.sqrt();
        }
        self.power.add(p);
    }

    /// Utilisation statistics kept elsewhere (the lanes engine's): the peak over the record
    /// and, per thruster, the sum and peak over the recorded steps.
    pub(in crate::model) fn add_utilisation(&mut self, max: f64, sums: &[f64], peaks: &[f64]) {
        self.out.max_thrust_utilisation = self.out.max_thrust_utilisation.max(max);
        for (i, (s, p)) in sums.iter().zip(peaks).enumerate() {
            self.util_sum[i] += s;
            self.out.thruster_peak_utilisation[i] = self.out.thruster_peak_utilisation[i].max(*p);
        }
    }

    /// A recorded step's azimuth travel (deg, all thrusters) and power proxy, summed by the
    /// caller as [`Record::thrusters`] sums them.
    pub(in crate::model) fn thruster_step(&mut self, travel_deg: f64, power: f64) {
        if self.recording {
            self.out.azimuth_travel_deg += travel_deg;
            self.power.add(power);
        }
    }

    /// One recorded step: stationkeeping and delivered force (body axes), the measurement
    /// point and the wave elevation.
    pub(in crate::model) fn step(
        &mut self,
        station_force: [f64; 3],
        delivered: [f64; 3],
        meas: [f64; 3],
        elevation: f64,
    ) {
        if !self.recording {
            return;
        }
        let out = &mut self.out;
        for k in 0..3 {
            self.fm[k].add(-station_force[k]);
            self.dm[k].add(-delivered[k]);
        }
        self.pm[0].add(meas[0]);
        self.pm[1].add(meas[1]);
        self.hm.add(meas[2].to_degrees());
        self.em.add(elevation);
        out.max_force = out
            .max_force
            .max((station_force[0].powi(2) + station_force[1].powi(2)).sqrt());
        out.radius_max = out.radius_max.max((meas[0] * meas[0] + meas[1] * meas[1]).sqrt());
        out.max_heading_deg = out.max_heading_deg.max(meas[2].to_degrees().abs());
        out.max_excursion[0] = out.max_excursion[0].max(meas[0].abs());
        out.max_excursion[1] = out.max_excursion[1].max(meas[1].abs());
        if meas[0] * meas[0] + meas[1] * meas[1] > self.r_out * self.r_out {
            self.outside += 1;
        }
    }

    /// [`Record::step`]'s sums and maxima accumulated elsewhere (the lanes engine's, by the same
    /// additions in the same order), in place of calling `step`.
    pub(in crate::model) fn set_step_sums(&mut self, s: &StepSums) {
        let m = |k: usize| Moments {
            n: s.n,
            sum: s.sum[k],
            sum2: s.sum2[k],
        };
        self.fm = [m(0), m(1), m(2)];
        self.dm = [m(3), m(4), m(5)];
        self.pm = [m(6), m(7)];
        self.hm = m(8);
        self.em = m(9);
        let out = &mut self.out;
        [out.max_force, out.radius_max, out.max_heading_deg] = [s.max[0], s.max[1], s.max[2]];
        out.max_excursion = [s.max[3], s.max[4]];
        self.outside = s.outside;
    }

    /// The transient after a thruster failure, over the observed steps from the failure on: the
    /// largest radius, and the recovery time (from the failure to the end of the last observed
    /// step outside the exceedance radius; 0 if it never leaves). A recorded step only, like
    /// every statistic.
    pub(in crate::model) fn after_failure(&mut self, step: u64, meas: [f64; 3]) {
        let Some((at, _, dt)) = self
            .failure
            .filter(|&(at, observed, _)| self.recording && step >= at && step < at + observed)
        else {
            return;
        };
        let r2 = meas[0] * meas[0] + meas[1] * meas[1];
        let out = &mut self.out;
        out.radius_max_after_failure = out.radius_max_after_failure.max(r2.sqrt());
        if r2 > self.r_out * self.r_out {
            out.recovery_time_s = out.recovery_time_s.max((step + 1 - at) as f64 * dt);
        }
    }

    /// The outcome of the record: means, SDs and maxima; `hs_components` from the drawn sea.
    pub(in crate::model) fn finish(self, n_thr: usize, hs_components: f64) -> Outcome {
        let (fm, dm, pm, hm) = (&self.fm, &self.dm, &self.pm, &self.hm);
        let mut out = self.out;
        out.mean_force = std::array::from_fn(|k| fm[k].mean());
        out.sd_force = std::array::from_fn(|k| fm[k].sd());
        out.mean_delivered = std::array::from_fn(|k| dm[k].mean());
        out.mean_position = [pm[0].mean(), pm[1].mean()];
        out.sd_position_xy = [pm[0].sd(), pm[1].sd()];
        out.sd_position = (pm[0].sd().powi(2) + pm[1].sd().powi(2)).sqrt();
        out.sd_heading_deg = hm.sd();
        out.mean_heading_deg = hm.mean();
        out.time_outside_radius = self.outside as f64 / hm.n.max(1.0);
        out.mean_power_proxy = self.power.mean();
        for i in 0..n_thr {
            out.thruster_mean_utilisation[i] = self.util_sum[i] / hm.n.max(1.0);
        }
        out.hs_components = hs_components;
        out.hs_record = 4.0 * self.em.sd();
        out
    }
}
