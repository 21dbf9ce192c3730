//! Thrust allocation (paper section 4.5.1; docs/physics.md section 6): least-squares (Moore-Penrose)
//! distribution of the demand tau = [X, Y, N] over the thrusters' Cartesian forces,
//! f = T^T (T T^T)^-1 tau with T the 3 x 2n extended configuration matrix (columns [1 0; 0 1;
//! -l_y l_x] per thruster), then the per-thruster cap and the keep-out zones.
//!
//! Keep-out zones are non-convex, so they are handled by projection and redistribution: a
//! thruster whose azimuth falls inside a zone is moved to the zone's nearest edge (keeping the
//! force component along that edge), its force is frozen, and the residual demand is re-solved
//! over the remaining free thrusters; repeated up to three times, after which any thruster still
//! in a zone is projected without redistribution. The cap then scales any thrust above the
//! maximum down to it. Neither constraint can be violated by the output.

use super::thrusters::{wrap, Thruster};

/// A forbidden sector of thrust azimuths for one thruster.
#[derive(Clone, Copy, Debug)]
pub struct KeepOut {
    pub thruster: usize,
    /// Centre of the sector (rad, body axes): the azimuth whose race hits the neighbour.
    pub centre: f64,
    /// Half width (rad) (paper: 15 deg).
    pub half_width: f64,
}

impl KeepOut {
    /// The zones that stop every thruster of each group from sending its race into another
    /// thruster of the same group (paper section 5.3: bow and stern groups).
    pub fn for_groups(thrusters: &[Thruster], groups: &[Vec<usize>], half_width: f64) -> Vec<Self> {
        let mut out = Vec::new();
        for g in groups {
            for &i in g {
                for &j in g {
                    if i != j {
                        let (dx, dy) = (thrusters[j].x - thrusters[i].x, thrusters[j].y - thrusters[i].y);
                        out.push(KeepOut {
                            thruster: i,
                            centre: wrap(dy.atan2(dx) + std::f64::consts::PI),
                            half_width,
                        });
                    }
                }
            }
        }
        out
    }

    pub fn contains(&self, azimuth: f64) -> bool {
        wrap(azimuth - self.centre).abs() < self.half_width - 1e-9
    }
}

/// One keep-out zone of one thruster with what its projection needs taken once: the lanes
/// engine's form of [`Allocator`]'s zones (`model::lanes`), the same numbers the reference
/// computes at each projection.
#[derive(Clone, Copy, Debug)]
pub struct ZoneForm {
    pub centre: f64,
    pub half_width: f64,
    /// Per side of the centre (0: below, the edge centre - half width; 1: at or above, centre +
    /// half width): the edge's (cos, sin), and whether that edge lies in another of the
    /// thruster's zones (a force projected onto it is dropped).
    pub edge: [(f64, f64); 2],
    pub edge_blocked: [bool; 2],
}

/// The allocator of one vessel and DP configuration.
#[derive(Clone, Debug)]
pub struct Allocator {
    lever: Vec<(f64, f64)>,
    max_thrust: Vec<f64>,
    keepouts: Vec<KeepOut>,
    /// T T^T (regularised) with every thruster free, and its determinant: the usual case.
    all_free: ([[f64; 3]; 3], f64),
}

/// Commanded thrust (N) and azimuth (rad) per thruster.
#[derive(Clone, Debug, Default)]
pub struct Allocation {
    pub thrust: Vec<f64>,
    pub azimuth: Vec<f64>,
    /// (cos, sin) of `azimuth`, from the allocated force where there is one.
    pub direction: Vec<(f64, f64)>,
    force: Vec<(f64, f64)>,
    free: Vec<bool>,
    angle: Vec<f64>,
}

impl Allocator {
    pub fn new(thrusters: &[Thruster], keepouts: Vec<KeepOut>) -> Self {
        let lever: Vec<(f64, f64)> = thrusters.iter().map(|t| (t.x, t.y)).collect();
        let a = normal_matrix(&lever, &vec![true; lever.len()]);
        Self {
            all_free: (a, det3(a)),
            lever,
            max_thrust: thrusters.iter().map(|t| t.max_thrust).collect(),
            keepouts,
        }
    }

    pub fn keepouts(&self) -> &[KeepOut] {
        &self.keepouts
    }

    /// Each thruster's lever arm (x, y) about the CG (m) and its cap (N).
    pub fn levers_and_caps(&self) -> impl Iterator<Item = ((f64, f64), f64)> + '_ {
        self.lever.iter().copied().zip(self.max_thrust.iter().copied())
    }

    /// T T^T with every thruster free and its determinant ([`Allocator::solve`]'s usual case).
    pub fn all_free_normal(&self) -> ([[f64; 3]; 3], f64) {
        self.all_free
    }

    /// Thruster `i`'s zones in the order the allocator tries them, with their edges.
    pub fn zone_forms(&self, i: usize) -> Vec<ZoneForm> {
        self.keepouts
            .iter()
            .filter(|k| k.thruster == i)
            .map(|k| {
                let edge_at = |side: f64| k.centre + side * k.half_width;
                let sc = |e: f64| {
                    let (s, c) = e.sin_cos();
                    (c, s)
                };
                ZoneForm {
                    centre: k.centre,
                    half_width: k.half_width,
                    edge: [sc(edge_at(-1.0)), sc(edge_at(1.0))],
                    edge_blocked: [-1.0, 1.0].map(|side| self.zone_of(i, edge_at(side)).is_some()),
                }
            })
            .collect()
    }

    /// The all-free least-squares solution as a linear map, per thruster the 2 x 3 matrix P_i
    /// of its force f_i = P_i tau (T^T (T T^T)^-1, as `solve` gives it): the lanes engine's
    /// allocation where no keep-out zone and no failed thruster applies.
    pub fn free_map(&self) -> Vec<[[f64; 3]; 2]> {
        let cols: Vec<[f64; 3]> = (0..3)
            .map(|c| {
                let e = std::array::from_fn(|r| if r == c { 1.0 } else { 0.0 });
                solve3_det(self.all_free.0, self.all_free.1, e).unwrap_or([0.0; 3])
            })
            .collect();
        self.lever
            .iter()
            .map(|&(lx, ly)| {
                std::array::from_fn(|row| {
                    std::array::from_fn(|c| {
                        let l = cols[c];
                        if row == 0 {
                            l[0] - ly * l[2]
                        } else {
                            l[1] + lx * l[2]
                        }
                    })
                })
            })
            .collect()
    }

    /// Least squares over the free thrusters: f = T^T (T T^T)^-1 tau.
    fn solve(&self, tau: [f64; 3], free: &[bool], f: &mut [(f64, f64)]) {
        let (a, det) = if free.iter().all(|&x| x) {
            self.all_free
        } else {
            let a = normal_matrix(&self.lever, free);
            (a, det3(a))
        };
        let Some(lambda) = solve3_det(a, det, tau) else {
            return;
        };
        for (i, &(lx, ly)) in self.lever.iter().enumerate() {
            if free[i] {
                f[i] = (lambda[0] - ly * lambda[2], lambda[1] + lx * lambda[2]);
            }
        }
    }

    fn zone_of(&self, i: usize, az: f64) -> Option<&KeepOut> {
        self.keepouts.iter().find(|k| k.thruster == i && k.contains(az))
    }

    fn has_zones(&self, i: usize) -> bool {
        self.keepouts.iter().any(|k| k.thruster == i)
    }

    /// The zone thruster `i`'s azimuth `az` falls in, if any.
    fn zone_at(&self, i: usize, az: f64) -> Option<&KeepOut> {
        if self.has_zones(i) {
            self.zone_of(i, az)
        } else {
            None
        }
    }

    /// Project thruster i's force `f` (azimuth `az`) onto the nearest edge of its zone `k`.
    fn project(&self, i: usize, k: &KeepOut, f: (f64, f64), az: f64) -> (f64, f64) {
        let side = if wrap(az - k.centre) >= 0.0 { 1.0 } else { -1.0 };
        let edge = k.centre + side * k.half_width;
        let (s, c) = edge.sin_cos();
        let along = (f.0 * c + f.1 * s).max(0.0);
        let p = (along * c, along * s);
        if self.zone_of(i, edge).is_some() {
            (0.0, 0.0)
        } else {
            p
        }
    }

    /// Allocate `tau`; `previous_azimuth` is kept for thrusters given no thrust.
    pub fn allocate(&self, tau: [f64; 3], previous_azimuth: &[f64], out: &mut Allocation) {
        self.allocate_without(tau, previous_azimuth, 0, out);
    }

    /// [`Allocator::allocate`] over every thruster but the `excluded` ones (bit i set for
    /// thruster i: failed thrusters the DP knows of), which are given no thrust.
    pub fn allocate_without(&self, tau: [f64; 3], previous_azimuth: &[f64], excluded: u32, out: &mut Allocation) {
        let n = self.lever.len();
        let mut f = std::mem::take(&mut out.force);
        let mut free = std::mem::take(&mut out.free);
        f.clear();
        f.resize(n, (0.0, 0.0));
        free.clear();
        free.resize(n, true);
        for (i, f) in free.iter_mut().enumerate() {
            *f = excluded >> i & 1 == 0;
        }
        // The azimuth of each free thruster's force as the last solve left it (NaN: not known),
        // so each force's atan2 is taken once.
        let mut angle = std::mem::take(&mut out.angle);
        angle.clear();
        angle.resize(n, f64::NAN);
        let mut residual = tau;
        for _pass in 0..3 {
            self.solve(residual, &free, &mut f);
            let mut changed = false;
            for i in 0..n {
                angle[i] = f64::NAN;
                if !free[i] || (f[i].0 == 0.0 && f[i].1 == 0.0) || !self.has_zones(i) {
                    continue;
                }
                let az = f[i].1.atan2(f[i].0);
                match self.zone_of(i, az) {
                    Some(k) => {
                        f[i] = self.project(i, k, f[i], az);
                        free[i] = false;
                        changed = true;
                    }
                    None => angle[i] = az,
                }
            }
            if !changed {
                break;
            }
            residual = tau;
            for i in (0..n).filter(|&i| !free[i]) {
                let (lx, ly) = self.lever[i];
                residual[0] -= f[i].0;
                residual[1] -= f[i].1;
                residual[2] -= lx * f[i].1 - ly * f[i].0;
            }
        }
        out.thrust.resize(n, 0.0);
        out.azimuth.resize(n, 0.0);
        out.direction.resize(n, (1.0, 0.0));
        for i in 0..n {
            let az = if angle[i].is_nan() {
                f[i].1.atan2(f[i].0)
            } else {
                angle[i]
            };
            let (fi, az) = match self.zone_at(i, az) {
                Some(k) => {
                    let p = self.project(i, k, f[i], az);
                    (p, p.1.atan2(p.0))
                }
                None => (f[i], az),
            };
            let norm = (fi.0 * fi.0 + fi.1 * fi.1).sqrt();
            let t = norm.min(self.max_thrust[i]);
            out.thrust[i] = t;
            if t > 1e-9 * self.max_thrust[i] {
                out.azimuth[i] = az;
                out.direction[i] = (fi.0 / norm, fi.1 / norm);
            } else {
                out.azimuth[i] = previous_azimuth[i];
                let (s, c) = previous_azimuth[i].sin_cos();
                out.direction[i] = (c, s);
            }
        }
        out.angle = angle;
        out.force = f;
        out.free = free;
    }
}

/// T T^T over the free thrusters (columns (1, 0, -ly) and (0, 1, lx) each), with Tikhonov
/// regularisation that keeps a rank-deficient free set solvable (least norm).
fn normal_matrix(lever: &[(f64, f64)], free: &[bool]) -> [[f64; 3]; 3] {
    let mut a = [[0.0; 3]; 3];
    for (i, &(lx, ly)) in lever.iter().enumerate() {
        if !free[i] {
            continue;
        }
        let cols = [[1.0, 0.0, -ly], [0.0, 1.0, lx]];
        for c in cols {
            for r in 0..3 {
                for s in 0..3 {
                    a[r][s] += c[r] * c[s];
                }
            }
        }
    }
    for (r, row) in a.iter_mut().enumerate() {
        row[r] += 1e-12;
    }
    a
}

fn det3(m: [[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Solve a 3x3 system by Cramer's rule; None when singular.
pub fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    solve3_det(a, det3(a), b)
}

/// Cramer's rule with the determinant of `a` already known.
fn solve3_det(a: [[f64; 3]; 3], d: f64, b: [f64; 3]) -> Option<[f64; 3]> {
    let det = det3;
    if d.abs() < 1e-300 {
        return None;
    }
    let mut x = [0.0; 3];
    for (c, xc) in x.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][c] = b[r];
        }
        *xc = det(m) / d;
    }
    Some(x)
}
