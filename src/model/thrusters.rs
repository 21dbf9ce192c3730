//! Azimuth thrusters: bollard curves, RPM lag, azimuth rate limit, and named thrust-loss effects
//! (`docs/physics.md` sections 6 and 7).

use std::f64::consts::PI;

/// The force and moment about the CG (N, N, N m, body axes) of thrusts `thrust` (N) at
/// azimuths `azimuth` (rad) from `thrusters`: sum T (cos a, sin a), and x T sin a - y T cos a
/// (the static force of an allocation, without the thruster dynamics).
pub fn thrust_force(thrusters: &[Thruster], thrust: &[f64], azimuth: &[f64]) -> [f64; 3] {
    let mut f = [0.0; 3];
    for (i, t) in thrusters.iter().enumerate() {
        let (s, c) = azimuth[i].sin_cos();
        let (fx, fy) = (thrust[i] * c, thrust[i] * s);
        f[0] += fx;
        f[1] += fy;
        f[2] += t.x * fy - t.y * fx;
    }
    f
}

/// One azimuth thruster at the campaign scale.
#[derive(Clone, Debug)]
pub struct Thruster {
    /// Position relative to the CG, body axes (m).
    pub x: f64,
    pub y: f64,
    /// Bollard coefficient k in T = k n^2 (N per rps^2): the paper's Eqs 1-6.
    pub bollard_k: f64,
    /// Thrust cap (N): the rated thrust, or below it where the thruster's redundancy group
    /// lacks the power for it ([`power_limited_thrust`]).
    pub max_thrust: f64,
    /// Rated thrust (N): 20 N per thruster at model scale (paper section 4.5.1).
    pub rated_thrust: f64,
    /// Propeller diameter D (m).
    pub diameter: f64,
    /// First-order time constant of the shaft speed (s).
    pub rpm_time_constant: f64,
    /// Azimuth slew rate limit (rad/s).
    pub azimuth_rate: f64,
}

/// A named, switchable thrust-loss effect. Delivered thrust = k n^2 x the product of every enabled
/// effect's factor (docs/physics.md section 7). To add an effect: add a variant, its `factor` arm,
/// its campaign key in `campaign::schema::LossSpec`, and its WGSL arm.
#[derive(Clone, Debug)]
pub enum ThrustLoss {
    /// A flat efficiency on every thruster (e.g. the measured bollard output ratio 0.93).
    UniformEfficiency { efficiency: f64 },
    /// Thruster-hull interaction (friction, Coanda): a flat factor (ABS: ~0.97).
    ThrusterHull { efficiency: f64 },
    /// Thruster-thruster interaction, Dang & Laheij (2004): a thruster in the race of another at
    /// distance x keeps t = 1 - 0.8^(x/D); off the race axis by phi (deg) it recovers to
    /// t_phi = t + (1 - t) phi^3 / (130 / t^3 + phi^3) (Lehn, as in ABS and DNV-ST-0111).
    ThrusterInteraction { pairs: Vec<InteractionPair> },
    /// Inflow from the vessel's motion (LF through the water, plus WF): the open-water thrust
    /// coefficient falls with the advance ratio, K_T ~ K_T0 (1 - kt_slope J), J = V_a / (n D), with
    /// V_a the thruster's velocity through the water along its thrust direction (m/s), n its
    /// shaft speed (rps) and D its diameter (m); J is held to [-1, 1], the linear range
    /// (docs/physics.md section 7).
    Inflow { kt_slope: f64 },
}

/// An (upstream, downstream) pair for the thruster-thruster interaction.
#[derive(Clone, Debug)]
pub struct InteractionPair {
    pub upstream: usize,
    pub downstream: usize,
    /// Bearing of the downstream thruster seen from the upstream one (rad, body axes).
    pub bearing: f64,
    /// Thrust fraction kept on the race axis, t = 1 - 0.8^(x/D) (-).
    pub axial_factor: f64,
}

impl InteractionPair {
    /// All ordered pairs of a thruster set, with Dang & Laheij's constant 0.8.
    pub fn all(thrusters: &[Thruster]) -> Vec<Self> {
        Self::with_base(thrusters, 0.8)
    }

    /// All ordered pairs with t = 1 - base^(x/D) on the race axis.
    pub fn with_base(thrusters: &[Thruster], base: f64) -> Vec<Self> {
        let mut pairs = Vec::new();
        for (j, up) in thrusters.iter().enumerate() {
            for (i, down) in thrusters.iter().enumerate() {
                if i == j {
                    continue;
                }
                let (dx, dy) = (down.x - up.x, down.y - up.y);
                let dist = dx.hypot(dy);
                pairs.push(Self {
                    upstream: j,
                    downstream: i,
                    bearing: dy.atan2(dx),
                    axial_factor: 1.0 - base.powf(dist / up.diameter),
                });
            }
        }
        pairs
    }
}

/// What a thruster delivers while its azimuth slews toward the command (docs/physics.md
/// section 6).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SlewPolicy {
    /// Thrust x max(0, cos(remaining azimuth error)): no thrust while pointing more than 90 deg
    /// away, as azimuth DP systems reduce pitch or RPM while turning.
    #[default]
    ReduceThrust,
    /// The commanded thrust throughout the slew.
    FullThrust,
}

/// The thrust cap (N) of a thruster of rated thrust `rated` (N) in a redundancy group whose
/// generators give `available` (W) to thrusters of `rated_sum` (W) rated power in all: with the
/// power proxy P = P_rated (T / T_rated)^1.5 (momentum theory at a fixed disc: P ~ T^1.5 / sqrt(2
/// rho A); docs/physics.md section 8), the group's power is shared in proportion to rating, so
/// each thruster may give T_rated (available / rated_sum)^(2/3), and its rated thrust where the
/// power suffices. A static split, as a power management system's per-thruster power limit: a
/// thruster running light does not lend its share to another of its group.
pub fn power_limited_thrust(rated: f64, available: f64, rated_sum: f64) -> f64 {
    if available >= rated_sum {
        rated
    } else {
        rated * (available / rated_sum).max(0.0).powf(2.0 / 3.0)
    }
}

/// Which way each thruster's first exact reversal turns: outboard, i.e. negative for port
/// thrusters (y < 0), positive for starboard and centreline ones.
pub fn initial_reversal(thrusters: &[Thruster]) -> Vec<bool> {
    thrusters.iter().map(|t| t.y < 0.0).collect()
}

/// Wrap an angle to (-pi, pi]; an angle already in range is returned unchanged (exactly, as on
/// the GPU).
pub fn wrap(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

/// The inflow factor 1 - kt_slope J at advance speed `va` (m/s) and `n_d` = n D (m/s), never
/// below zero; J is held to [-1, 1] (an idle shaft, n D = 0, delivers nothing to lose).
pub fn inflow_factor(kt_slope: f64, va: f64, n_d: f64) -> f64 {
    if n_d <= 0.0 {
        return 1.0;
    }
    (1.0 - kt_slope * (va / n_d).clamp(-1.0, 1.0)).max(0.0)
}

/// Lehn's angle recovery of the Dang & Laheij factor t at race-axis offset `phi_deg`.
pub fn interaction_factor(t: f64, phi_deg: f64) -> f64 {
    let p3 = phi_deg.abs().powi(3);
    t + (1.0 - t) * p3 / (130.0 / t.powi(3) + p3)
}

impl ThrustLoss {
    /// Factor on thruster `i` given the thrusters' actual state (azimuth, bollard thrust, shaft
    /// speed and inflow velocity).
    pub fn factor(&self, i: usize, thrusters: &[Thruster], state: &ThrusterState) -> f64 {
        let (azimuth, thrust) = (&state.azimuth, &state.bollard);
        match self {
            ThrustLoss::UniformEfficiency { efficiency } | ThrustLoss::ThrusterHull { efficiency } => *efficiency,
            ThrustLoss::ThrusterInteraction { pairs } => {
                let mut f = 1.0;
                for p in pairs.iter().filter(|p| p.downstream == i) {
                    if thrust[p.upstream] <= 0.0 {
                        continue;
                    }
                    // The race leaves the upstream thruster opposite to its thrust.
                    let race = azimuth[p.upstream] + PI;
                    let phi = wrap(race - p.bearing).to_degrees();
                    f *= interaction_factor(p.axial_factor, phi);
                }
                f
            }
            ThrustLoss::Inflow { kt_slope } => {
                let Some(v) = state.inflow.get(i) else {
                    return 1.0;
                };
                let (s, c) = azimuth[i].sin_cos();
                inflow_factor(*kt_slope, v[0] * c + v[1] * s, state.rps[i] * thrusters[i].diameter)
            }
        }
    }
}

/// Actual state of the thrusters: shaft speed (rps) and azimuth (rad).
#[derive(Clone, Debug)]
pub struct ThrusterState {
    pub rps: Vec<f64>,
    pub azimuth: Vec<f64>,
    /// Delivered thrust (N) after losses, per thruster.
    pub thrust: Vec<f64>,
    /// Bollard thrust k n^2 before losses (N).
    bollard: Vec<f64>,
    /// Per-step RPM lag factor 1 - exp(-dt / T) per thruster, and the dt it is for.
    lag: Vec<f64>,
    lag_dt: f64,
    /// Per thruster: the next exact 180 deg reversal turns the negative way. Starts outboard
    /// (port thrusters negative, starboard and centreline positive) and alternates, so a
    /// port-starboard symmetric layout stays symmetric (docs/physics.md section 6).
    pub reversal_negative: Vec<bool>,
    /// Velocity of each thruster through the water, body axes (m/s), set by the caller before a
    /// step when an inflow loss is on; empty means bollard conditions.
    pub inflow: Vec<[f64; 2]>,
}

impl ThrusterState {
    pub fn new(n: usize) -> Self {
        Self {
            rps: vec![0.0; n],
            azimuth: vec![0.0; n],
            thrust: vec![0.0; n],
            bollard: vec![0.0; n],
            lag: Vec::new(),
            lag_dt: f64::NAN,
            reversal_negative: Vec::new(),
            inflow: Vec::new(),
        }
    }

    /// Bollard thrust k n^2 of thruster `i` before losses (N), as of the last step.
    pub fn bollard(&self, i: usize) -> f64 {
        self.bollard[i]
    }

    /// Start in steady state at the commanded thrusts and azimuths.
    pub fn settle(&mut self, thrusters: &[Thruster], thrust_cmd: &[f64], azimuth_cmd: &[f64]) {
        for (i, t) in thrusters.iter().enumerate() {
            self.rps[i] = (thrust_cmd[i] / t.bollard_k).sqrt();
            self.azimuth[i] = azimuth_cmd[i];
        }
    }

    /// Advance one step of `dt`: the DP turns commanded thrust into RPS by the bollard curve;
    /// the shaft follows with a first-order lag and the azimuth slews at its rate limit. Then
    /// the delivered thrust is k n^2 times every loss factor. Returns the delivered body force
    /// [X, Y, N] about the CG.
    pub fn step(
        &mut self,
        thrusters: &[Thruster],
        losses: &[ThrustLoss],
        thrust_cmd: &[f64],
        azimuth_cmd: &[f64],
        dt: f64,
    ) -> [f64; 3] {
        self.step_with_directions(
            thrusters,
            losses,
            thrust_cmd,
            azimuth_cmd,
            None,
            SlewPolicy::default(),
            dt,
        )
    }

    /// As [`Self::step`], with the commanded directions (cos, sin) of `azimuth_cmd` when the
    /// caller has them: a thruster that has reached its command then needs no trigonometry.
    pub fn step_with_directions(
        &mut self,
        thrusters: &[Thruster],
        losses: &[ThrustLoss],
        thrust_cmd: &[f64],
        azimuth_cmd: &[f64],
        direction_cmd: Option<&[(f64, f64)]>,
        policy: SlewPolicy,
        dt: f64,
    ) -> [f64; 3] {
        if self.reversal_negative.len() != thrusters.len() {
            self.reversal_negative = initial_reversal(thrusters);
        }
        if self.lag_dt != dt || self.lag.len() != thrusters.len() {
            self.lag = thrusters
                .iter()
                .map(|t| 1.0 - (-dt / t.rpm_time_constant).exp())
                .collect();
            self.lag_dt = dt;
        }
        for (i, t) in thrusters.iter().enumerate() {
            let max_turn = t.azimuth_rate * dt;
            // Slew toward the command at the rate limit; within one step of it, arrive exactly.
            let mut delta = wrap(azimuth_cmd[i] - self.azimuth[i]);
            if delta.abs() > PI - 1e-6 {
                // An exact reversal has no shorter way: turn as the thruster's reversal side says.
                delta = if self.reversal_negative[i] { -PI } else { PI };
                self.reversal_negative[i] = !self.reversal_negative[i];
            }
            let (azimuth, error) = if delta.abs() <= max_turn {
                (azimuth_cmd[i], 0.0)
            } else {
                let turn = delta.clamp(-max_turn, max_turn);
                (wrap(self.azimuth[i] + turn), delta - turn)
            };
            self.azimuth[i] = azimuth;
            let reduce = if policy == SlewPolicy::ReduceThrust && error != 0.0 {
                error.cos().max(0.0)
            } else {
                1.0
            };
            let n_cmd = (thrust_cmd[i] * reduce / t.bollard_k).sqrt();
            self.rps[i] += (n_cmd - self.rps[i]) * self.lag[i];
            self.bollard[i] = t.bollard_k * self.rps[i] * self.rps[i];
        }
        let mut force = [0.0; 3];
        for (i, t) in thrusters.iter().enumerate() {
            let f: f64 = losses.iter().map(|l| l.factor(i, thrusters, self)).product();
            self.thrust[i] = self.bollard[i] * f;
            let (c, s) = match direction_cmd {
                Some(d) if self.azimuth[i] == azimuth_cmd[i] => d[i],
                _ => {
                    let (s, c) = self.azimuth[i].sin_cos();
                    (c, s)
                }
            };
            let (fx, fy) = (self.thrust[i] * c, self.thrust[i] * s);
            force[0] += fx;
            force[1] += fy;
            force[2] += t.x * fy - t.y * fx;
        }
        force
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dang_laheij_limits() {
        // On the race axis nothing is recovered; far off it everything is.
        let t = 1.0 - 0.8f64.powf(4.0);
        assert!((interaction_factor(t, 0.0) - t).abs() < 1e-12);
        assert!(interaction_factor(t, 90.0) > 0.99);
        // Monotone recovery with angle.
        assert!(interaction_factor(t, 10.0) < interaction_factor(t, 20.0));
    }

    /// A thruster at the CG: k 0.04, 20 N cap, D 0.125 m, 1 rad/s slew, RPM lag `tau` (s).
    fn one_thruster(tau: f64) -> Thruster {
        Thruster {
            x: 0.0,
            y: 0.0,
            bollard_k: 0.04,
            max_thrust: 20.0,
            rated_thrust: 20.0,
            diameter: 0.125,
            rpm_time_constant: tau,
            azimuth_rate: 1.0,
        }
    }

    #[test]
    fn rpm_lag_reaches_63_percent_after_one_time_constant() {
        let th = [one_thruster(0.5)];
        let mut s = ThrusterState::new(1);
        let dt = 0.001;
        for _ in 0..500 {
            s.step(&th, &[], &[10.0], &[0.0], dt);
        }
        let n_cmd = (10.0f64 / 0.04).sqrt();
        assert!((s.rps[0] / n_cmd - (1.0 - (-1.0f64).exp())).abs() < 1e-3);
        // Azimuth rate: 1 rad/s for 0.5 s turns by 0.5 rad toward a 2 rad command.
        let mut s = ThrusterState::new(1);
        for _ in 0..500 {
            s.step(&th, &[], &[10.0], &[2.0], dt);
        }
        assert!((s.azimuth[0] - 0.5).abs() < 1e-9);
    }

    #[test]
    fn inflow_loss_follows_the_advance_ratio() {
        let th = [one_thruster(0.01)];
        let losses = [ThrustLoss::Inflow { kt_slope: 1.5 }];
        // Thrust along +y (azimuth 90 deg); the thruster moves at 0.1 m/s along +y and 0.3 m/s
        // along x (the cross-flow does not enter the axial inflow).
        let mut s = ThrusterState::new(1);
        s.inflow = vec![[0.3, 0.1]];
        let az = std::f64::consts::FRAC_PI_2;
        s.settle(&th, &[10.0], &[az]);
        s.step(&th, &losses, &[10.0], &[az], 0.001);
        let n = (10.0f64 / 0.04).sqrt();
        let j = 0.1 / (n * 0.125);
        assert!((s.thrust[0] / (10.0 * (1.0 - 1.5 * j)) - 1.0).abs() < 1e-9);
        // Moving against the thrust raises it; never below zero, J held to [-1, 1].
        assert!(inflow_factor(1.5, -0.1, 1.0) > 1.0);
        assert_eq!(inflow_factor(1.5, 5.0, 1.0), 0.0);
        assert_eq!(inflow_factor(0.5, 5.0, 1.0), 0.5);
        assert_eq!(inflow_factor(1.5, 0.3, 0.0), 1.0);
    }
}
