//! Wind and current loads (`docs/physics.md` section 4).

use std::f64::consts::PI;

/// Wind-load coefficients: Blendermann (1994), as coded in the MSS toolbox `blendermann94.m`, or a
/// user table. Loads X = q CX A_F, Y = q CY A_L, N = q CN A_L L_oa with q = 0.5 rho_air V_r^2.
#[derive(Clone, Debug)]
pub struct WindCoefficients {
    /// Frontal and lateral projected wind areas A_F, A_L (m^2).
    pub frontal_area: f64,
    pub lateral_area: f64,
    /// Length overall L_oa (m).
    pub length_overall: f64,
    /// Centroid of the lateral area ahead of the CG, s_L (m) (WindCoefficients measures it from
    /// midships; the campaign gives it relative to the CG).
    pub lateral_centroid: f64,
    /// Transverse drag coefficient CDt (-) (drilling vessel: 1.0).
    pub cd_transverse: f64,
    /// Longitudinal drag coefficients for bow and stern wind, CDl_AF (-) (0.85 / 0.925).
    pub cd_longitudinal_bow: f64,
    pub cd_longitudinal_stern: f64,
    /// Cross-force parameter delta (-) (0.10).
    pub delta: f64,
    /// A measured or published coefficient table, used instead of Blendermann's formulas.
    pub table: Option<WindTable>,
}

/// CX, CY, CN against the relative wind angle from the bow, for winds from 0 to 180 deg on the
/// starboard side (CY < 0 pushes to port), linearly interpolated; port winds are mirrored.
#[derive(Clone, Debug)]
pub struct WindTable {
    /// Angles (rad), ascending, within [0, pi]; at most 37 entries (the GPU's table size).
    pub angle: Vec<f64>,
    pub cx: Vec<f64>,
    pub cy: Vec<f64>,
    pub cn: Vec<f64>,
}

impl WindTable {
    /// Interpolated (CX, CY, CN) at angle g in [0, pi], clamped at the ends.
    pub fn at(&self, g: f64) -> (f64, f64, f64) {
        let n = self.angle.len();
        let k = self.angle.partition_point(|&a| a <= g).clamp(1, n - 1);
        let (a0, a1) = (self.angle[k - 1], self.angle[k]);
        let f = ((g - a0) / (a1 - a0)).clamp(0.0, 1.0);
        let lerp = |v: &[f64]| v[k - 1] + f * (v[k] - v[k - 1]);
        (lerp(&self.cx), lerp(&self.cy), lerp(&self.cn))
    }
}

impl WindCoefficients {
    /// Wind load about the CG in body axes [X (N), Y (N), N (N m)] for a relative wind of speed
    /// `speed` (m/s) coming from `angle` (rad; 0 = on the bow, +pi/2 = from starboard).
    /// A wind from starboard pushes to port: Y < 0.
    pub fn load(&self, rho_air: f64, speed: f64, angle: f64) -> [f64; 3] {
        let q = 0.5 * rho_air * speed * speed;
        let g = angle.sin().atan2(angle.cos()); // wrap to (-pi, pi]
        let side = g.signum();
        let g = g.abs(); // 0..pi, mirrored for port winds
        let (cx, cy, cn) = match &self.table {
            Some(t) => t.at(g),
            None => {
                let cdl = if g < PI / 2.0 {
                    self.cd_longitudinal_bow
                } else {
                    self.cd_longitudinal_stern
                };
                // Blendermann's cross-force denominator compares the longitudinal coefficient on
                // the lateral-area basis, CDl = CDl_AF A_F / A_L, with CDt (MSS `blendermann94.m`).
                let cdl_lateral = cdl * (self.frontal_area / self.lateral_area);
                let d = 1.0 - 0.5 * self.delta * (1.0 - cdl_lateral / self.cd_transverse) * (2.0 * g).sin().powi(2);
                let cy = -self.cd_transverse * g.sin() / d;
                (
                    -cdl * g.cos() / d,
                    cy,
                    (self.lateral_centroid / self.length_overall - 0.18 * (g - PI / 2.0)) * cy,
                )
            }
        };
        [
            q * cx * self.frontal_area,
            side * q * cy * self.lateral_area,
            side * q * cn * self.lateral_area * self.length_overall,
        ]
    }
}

/// NPD / ISO 19901-1 (Froya) gust spectrum of the longitudinal wind speed at height z:
/// S(f) = 320 (U0/10)^2 (z/10)^0.45 / (1 + f~^n)^(5/(3n)), f~ = 172 f (z/10)^(2/3) (U0/10)^-0.75,
/// n = 0.468; U0 the 1-hour mean at 10 m (m/s), S in m^2/s^2 per Hz, full scale.
pub fn npd_spectrum(u0: f64, z: f64, f: f64) -> f64 {
    let n = 0.468;
    let ft = 172.0 * f * (z / 10.0).powf(2.0 / 3.0) * (u0 / 10.0).powf(-0.75);
    320.0 * (u0 / 10.0).powi(2) * (z / 10.0).powf(0.45) / (1.0 + ft.powf(n)).powf(5.0 / (3.0 * n))
}

/// Current drag on the hull (Fossen 2021 section 6.7; docs/physics.md section 4): surge by the ITTC-57
/// friction line with a form factor, sway and yaw by cross-flow drag integrated along the hull.
#[derive(Clone, Debug)]
pub struct CurrentDrag {
    /// Water density (kg/m^3) and kinematic viscosity (m^2/s) at the campaign scale.
    pub rho: f64,
    pub viscosity: f64,
    /// Length, draft (m), wetted surface (m^2).
    pub length: f64,
    pub draft: f64,
    pub wetted_surface: f64,
    /// Form factor k in C = (1 + k) C_F (-).
    pub form_factor: f64,
    /// Cross-flow drag coefficient C_D (-) (Hoerner: ~0.65 for B/2T = 1.9).
    pub cross_flow_cd: f64,
}

/// Gauss-Legendre nodes and weights on [-1, 1] for the cross-flow integral (8 points).
pub(crate) const GL8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
];

impl CurrentDrag {
    /// Drag [X, Y, N] (N, N, N m) for the hull's velocity relative to the water
    /// (u_r, v_r in m/s, r in rad/s, body axes).
    pub fn load(&self, u_r: f64, v_r: f64, r: f64) -> [f64; 3] {
        // The ITTC-57 line holds for Re above ~1e5 (it is singular at Re = 100); below that the
        // force is negligible anyway, so Re is floored there.
        let re = (u_r.abs() * self.length / self.viscosity).max(1e5);
        let cf = 0.075 / (re.log10() - 2.0).powi(2);
        let x = -0.5 * self.rho * (1.0 + self.form_factor) * cf * self.wetted_surface * u_r * u_r.abs();
        let half = 0.5 * self.length;
        let k = -0.5 * self.rho * self.draft * self.cross_flow_cd;
        let (mut y, mut n) = (0.0, 0.0);
        for (xi, wi) in GL8 {
            let xs = xi * half;
            let vl = v_r + xs * r;
            y += wi * vl * vl.abs();
            n += wi * xs * vl * vl.abs();
        }
        [x, k * y * half, k * n * half]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drillship() -> WindCoefficients {
        WindCoefficients {
            frontal_area: 1.0,
            lateral_area: 4.0,
            length_overall: 5.0,
            lateral_centroid: 0.2,
            cd_transverse: 1.0,
            cd_longitudinal_bow: 0.85,
            cd_longitudinal_stern: 0.925,
            delta: 0.1,
            table: None,
        }
    }

    #[test]
    fn blendermann_limits() {
        let b = drillship();
        let q = 0.5 * 1.2 * 4.0; // V = 2 m/s
        let head = b.load(1.2, 2.0, 0.0);
        assert!((head[0] + q * 0.85).abs() < 1e-12 && head[1].abs() < 1e-12);
        let beam = b.load(1.2, 2.0, PI / 2.0);
        assert!((beam[1] + q * 4.0).abs() < 1e-9, "{beam:?}");
        // Beam wind acts at the lateral centroid: N = s_L * Y.
        assert!((beam[2] - 0.2 * beam[1]).abs() < 1e-9);
        // Port wind mirrors starboard wind.
        let port = b.load(1.2, 2.0, -PI / 3.0);
        let stbd = b.load(1.2, 2.0, PI / 3.0);
        assert!((port[0] - stbd[0]).abs() < 1e-12 && (port[1] + stbd[1]).abs() < 1e-12);
    }

    /// At 45 deg the cross-force denominator uses the longitudinal coefficient on the lateral
    /// area's basis, CDl = CDl_AF A_F / A_L (MSS `blendermann94.m`; 0.2125 here, not 0.85):
    /// CY = -CDt sin g / (1 - delta/2 (1 - CDl/CDt) sin^2 2g), written out independently.
    #[test]
    fn blendermann_cross_force_on_the_lateral_basis() {
        let b = drillship();
        let g = PI / 4.0;
        let q = 0.5 * 1.2 * 4.0;
        let cdl = 0.85 * 1.0 / 4.0;
        let d = 1.0 - 0.5 * 0.1 * (1.0 - cdl / 1.0) * 1.0;
        let f = b.load(1.2, 2.0, g);
        assert!((f[1] / (q * 4.0) + (g.sin() / d)).abs() < 1e-12, "{f:?}");
        assert!((f[0] / (q * 1.0) + 0.85 * g.cos() / d).abs() < 1e-12, "{f:?}");
    }

    /// A table holding Blendermann's own values at 5 deg steps reproduces the formula at the
    /// nodes and interpolates linearly between them.
    #[test]
    fn wind_table_interpolates() {
        let b = drillship();
        let angles: Vec<f64> = (0..=36).map(|k| (k as f64 * 5.0).to_radians()).collect();
        let q = 0.5 * 1.2 * 4.0;
        let coef = |g: f64| {
            let f = b.load(1.2, 2.0, g);
            (f[0] / (q * 1.0), f[1] / (q * 4.0), f[2] / (q * 4.0 * 5.0))
        };
        let mut t = WindCoefficients {
            table: Some(WindTable {
                angle: angles.clone(),
                cx: vec![],
                cy: vec![],
                cn: vec![],
            }),
            ..b.clone()
        };
        let tab = t.table.as_mut().unwrap();
        for &a in &angles {
            let (x, y, n) = coef(a);
            tab.cx.push(x);
            tab.cy.push(y);
            tab.cn.push(n);
        }
        let node = t.load(1.2, 2.0, 35f64.to_radians());
        let exact = b.load(1.2, 2.0, 35f64.to_radians());
        for k in 0..3 {
            assert!((node[k] - exact[k]).abs() < 1e-12);
        }
        let mid = t.load(1.2, 2.0, 37.5f64.to_radians());
        let a = b.load(1.2, 2.0, 35f64.to_radians());
        let c = b.load(1.2, 2.0, 40f64.to_radians());
        assert!((mid[1] - 0.5 * (a[1] + c[1])).abs() < 1e-12);
        // Port winds mirror.
        let port = t.load(1.2, 2.0, -37.5f64.to_radians());
        assert!((port[1] + mid[1]).abs() < 1e-12 && (port[0] - mid[0]).abs() < 1e-12);
    }

    #[test]
    fn cross_flow_drag_of_pure_sway_is_the_strip_sum() {
        let c = CurrentDrag {
            rho: 1000.0,
            viscosity: 1e-6,
            length: 5.0,
            draft: 0.3,
            wetted_surface: 8.3,
            form_factor: 0.2,
            cross_flow_cd: 0.65,
        };
        let f = c.load(0.0, 0.1, 0.0);
        assert!((f[1] + 0.5 * 1000.0 * 0.3 * 0.65 * 5.0 * 0.01).abs() < 1e-9);
        assert!(f[2].abs() < 1e-12);
        // Pure yaw: Y = 0 by symmetry; N opposes r, |N| = 0.5 rho T Cd r^2 L^4 / 32. The 8-point
        // Gauss rule is not exact for |x|^3: it is within 0.1%.
        let f = c.load(0.0, 0.0, 0.02);
        let expect = 0.5 * 1000.0 * 0.3 * 0.65 * 0.02f64.powi(2) * 5.0f64.powi(4) / 32.0;
        assert!(f[1].abs() < 1e-12 && (f[2] / -expect - 1.0).abs() < 1e-3, "{f:?}");
    }
}
