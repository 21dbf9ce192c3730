//! The hull's loads for a lane vector of realisations: the same terms as the reference's
//! `Environment` and `loads` in `model::sim` (docs/physics.md section 4), branch-free.

use std::f64::consts::{FRAC_PI_2, LOG10_E};

use super::simd::{atan2, ln, vecs, M, V};
use crate::model::{Condition, Vessel};

/// R(psi) per lane, its sine and cosine taken once.
#[derive(Clone, Copy)]
pub(super) struct Rot {
    pub s: V,
    pub c: V,
}

impl Rot {
    #[inline(always)]
    pub fn of(psi: V) -> Self {
        let (s, c) = super::simd::sin_cos(psi);
        Self { s, c }
    }
    /// Body to earth.
    #[inline(always)]
    pub fn apply(&self, v: [V; 2]) -> [V; 2] {
        [
            self.c.mul_add(v[0], -(self.s * v[1])),
            self.s.mul_add(v[0], self.c * v[1]),
        ]
    }
    /// Earth to body.
    #[inline(always)]
    pub fn apply_t(&self, v: [V; 2]) -> [V; 2] {
        [
            self.c.mul_add(v[0], self.s * v[1]),
            self.c.mul_add(v[1], -(self.s * v[0])),
        ]
    }
}

/// What the loads need of the case, taken once.
pub(super) struct Hull<'a> {
    pub vessel: &'a Vessel,
    pub cond: &'a Condition,
    /// cos and sin of the wind's coming-from direction.
    wind_dir: [f64; 2],
    /// Water velocity of the current, earth frame (m/s).
    water: [f64; 2],
}

impl<'a> Hull<'a> {
    pub fn new(vessel: &'a Vessel, cond: &'a Condition) -> Self {
        let (wind_dir, water) = crate::model::sim::wind_and_water(cond);
        Self {
            vessel,
            cond,
            wind_dir,
            water,
        }
    }

    /// Wind speed of the step: mean plus gust, never negative.
    #[inline(always)]
    pub fn wind_speed(&self, gust: V) -> V {
        self.cond
            .wind
            .as_ref()
            .map_or(V::zero(), |w| (gust + w.speed).max(V::zero()))
    }

    /// The wind load (body axes) for a wind speed, heading and body velocity: Blendermann's
    /// coefficients (or the vessel's table) at the relative wind, as `WindCoefficients::load`.
    #[inline(always)]
    pub fn wind_load(&self, speed: V, r: &Rot, nu: &[V; 3]) -> [V; 3] {
        if self.cond.wind.is_none() {
            return [V::zero(); 3];
        }
        let air = [-speed * self.wind_dir[0], -speed * self.wind_dir[1]];
        let a = r.apply_t(air);
        let rel = [a[0] - nu[0], a[1] - nu[1]];
        let v = V::hypot2(rel[0], rel[1]).sqrt();
        let calm = v.eq(V::zero());
        // The wind comes from angle = atan2(-rel_y, -rel_x); g = |angle|, mirrored for port.
        let angle = atan2(-rel[1], -rel[0]);
        let w = &self.vessel.wind;
        if w.table.is_some() {
            let f: [[f64; 3]; super::LANES] = std::array::from_fn(|i| {
                if calm.at(i) {
                    [0.0; 3]
                } else {
                    w.load(self.vessel.rho_air, v.0[i], angle.0[i])
                }
            });
            return std::array::from_fn(|k| V(std::array::from_fn(|i| f[i][k])));
        }
        let q = 0.5 * self.vessel.rho_air * v * v;
        let side = angle.map(f64::signum);
        let g = angle.abs();
        let inv = 1.0 / calm.select(V::splat(1.0), v);
        let (sin_g, cos_g) = (rel[1].abs() * inv, -rel[0] * inv);
        let bow = g.lt(V::splat(FRAC_PI_2));
        let cdl = bow.select(V::splat(w.cd_longitudinal_bow), V::splat(w.cd_longitudinal_stern));
        let sin_2g = 2.0 * sin_g * cos_g;
        // CDl on the lateral-area basis in the denominator (model::environment::WindCoefficients::load).
        let cdl_lateral = cdl * (w.frontal_area / w.lateral_area);
        let d = 1.0 - 0.5 * w.delta * (1.0 - cdl_lateral / w.cd_transverse) * (sin_2g * sin_2g);
        let inv_d = 1.0 / d;
        let cy = -w.cd_transverse * sin_g * inv_d;
        let cx = -cdl * cos_g * inv_d;
        let cn = (w.lateral_centroid / w.length_overall - 0.18 * (g - FRAC_PI_2)) * cy;
        let f = [
            q * cx * w.frontal_area,
            side * q * cy * w.lateral_area,
            side * q * cn * w.lateral_area * w.length_overall,
        ];
        vecs(|k| calm.select(V::zero(), f[k]))
    }

    /// Body velocity relative to the water.
    #[inline(always)]
    pub fn relative_velocity(&self, r: &Rot, nu: &[V; 3]) -> [V; 3] {
        if self.cond.current.is_none() {
            return *nu;
        }
        let water = r.apply_t([V::splat(self.water[0]), V::splat(self.water[1])]);
        [nu[0] - water[0], nu[1] - water[1], nu[2]]
    }

    /// Current drag (ITTC-57 surge, cross-flow sway and yaw; `CurrentDrag::load`) on `nu_r`,
    /// less the linear LF damping on the velocity over ground `nu`.
    #[inline(always)]
    pub fn hull_load(&self, nu_r: &[V; 3], nu: &[V; 3]) -> [V; 3] {
        let c = &self.vessel.current_drag;
        let u = nu_r[0];
        let re = (u.abs() * (c.length / c.viscosity)).max(V::splat(1e5));
        let l = ln(re) * LOG10_E - 2.0;
        let cf = 0.075 / (l * l);
        let x = -0.5 * c.rho * (1.0 + c.form_factor) * cf * c.wetted_surface * u * u.abs();
        let half = 0.5 * c.length;
        let k = -0.5 * c.rho * c.draft * c.cross_flow_cd;
        let (mut y, mut n) = (V::zero(), V::zero());
        for (xi, wi) in crate::model::environment::GL8 {
            let xs = xi * half;
            let vl = nu_r[1] + xs * nu_r[2];
            let q = vl * vl.abs();
            y = V::splat(wi).mul_add(q, y);
            n = V::splat(wi * xs).mul_add(q, n);
        }
        let drag = [x, k * y * half, k * n * half];
        let d = self.vessel.linear_damping;
        vecs(|k| drag[k] - d[k] * nu[k])
    }
}

/// Coriolis and centripetal forces -C(nu) nu (rigid body about the CG and added mass; the
/// reference's `coriolis`, Fossen 2021 eqs 6.43 and 6.48).
#[inline(always)]
pub(super) fn coriolis(v: &Vessel, nu: &[V; 3], nu_r: &[V; 3]) -> [V; 3] {
    let m = v.mass;
    let a = v.added_mass;
    let [u, vv, r] = *nu;
    let ya = a[1][1] * nu_r[1] + a[1][2] * r;
    let xa = a[0][0] * nu_r[0];
    [m * vv * r + ya * r, -m * u * r - xa * r, -(ya * nu_r[0]) + xa * nu_r[1]]
}

/// Mooring springs about the rest position (body axes).
#[inline(always)]
pub(super) fn mooring(stiffness: &[f64; 3], eta: &[V; 3], rest: [f64; 3], r: &Rot) -> [V; 3] {
    let fe = [-stiffness[0] * (eta[0] - rest[0]), -stiffness[1] * (eta[1] - rest[1])];
    let fb = r.apply_t(fe);
    [fb[0], fb[1], -stiffness[2] * eta[2]]
}

/// Lanes whose state left the bounds of a sane simulation (the reference's `diverged`).
#[inline(always)]
pub(super) fn diverged(eta: &[V; 3], nu: &[V; 3]) -> M {
    use crate::outcome::{DIVERGED_HEADING_RAD, DIVERGED_POSITION_M};
    let ok = eta[0]
        .abs()
        .lt(V::splat(DIVERGED_POSITION_M))
        .and(eta[1].abs().lt(V::splat(DIVERGED_POSITION_M)))
        .and(eta[2].abs().lt(V::splat(DIVERGED_HEADING_RAD)));
    let big = V::splat(f64::MAX);
    let finite = nu[0].abs().le(big).and(nu[1].abs().le(big)).and(nu[2].abs().le(big));
    ok.and(finite).not()
}
