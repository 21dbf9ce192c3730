//! The reference allocator (`model::allocation::Allocator::allocate_without`, docs/physics.md
//! section 6) in lane form, for a lane vector whose lanes have keep-out zones or failed
//! thrusters: least squares over each lane's free thrusters (the normal matrix summed under
//! masks, Cramer's rule per lane), the zones' projection and redistribution as masks over the
//! same three passes, a lane leaving the passes where the reference's loop breaks, then the
//! cap. The same least squares in the same order as the reference;
//! whether a force lies in a zone is judged from its components (cos of its angle to the
//! zone's centre above cos of the half width less 1e-9 rad, the side from the cross product)
//! where the reference compares atan2's angle, so the two can differ only for a force within
//! rounding of a zone's edge, and a lane otherwise agrees with the reference to rounding.

use super::simd::{M, V};
use crate::model::allocation::{Allocator, ZoneForm};
use crate::model::MAX_THRUSTERS;

/// What the lane-form allocation needs of the allocator, taken once per run.
pub(super) struct LaneAllocator {
    lever: Vec<(f64, f64)>,
    caps: Vec<f64>,
    zones: Vec<Vec<Zone>>,
    all_free: ([[f64; 3]; 3], f64),
}

/// A zone with its centre's direction (cos, sin) and the cosine of its half width less the
/// reference's 1e-9 rad: a force f lies in it where f . axis > |f| cos_inside.
struct Zone {
    form: ZoneForm,
    axis: (f64, f64),
    cos_inside: f64,
}

/// Per thruster and lane: the allocated force (body axes, N) after the zones, before the cap.
pub(super) type Forces = [[V; 2]; MAX_THRUSTERS];

impl LaneAllocator {
    pub fn new(a: &Allocator) -> Self {
        let (lever, caps) = a.levers_and_caps().unzip();
        let lever: Vec<(f64, f64)> = lever;
        Self {
            zones: (0..lever.len())
                .map(|i| {
                    a.zone_forms(i)
                        .into_iter()
                        .map(|form| Zone {
                            axis: (form.centre.cos(), form.centre.sin()),
                            cos_inside: (form.half_width - 1e-9).cos(),
                            form,
                        })
                        .collect()
                })
                .collect(),
            lever,
            caps,
            all_free: a.all_free_normal(),
        }
    }

    /// Thruster `i`'s cap (N).
    pub fn cap(&self, i: usize) -> f64 {
        self.caps[i]
    }

    /// Allocate `tau` per lane over every thruster but those `excluded` in the lane (a mask per
    /// thruster); returns each thruster's force per lane, its cap not yet applied.
    #[inline(always)]
    pub fn forces(&self, tau: [V; 3], excluded: &[M; MAX_THRUSTERS]) -> Forces {
        let n = self.lever.len();
        let mut f = [[V::zero(); 2]; MAX_THRUSTERS];
        let mut free = [M::splat(false); MAX_THRUSTERS];
        for i in 0..n {
            free[i] = excluded[i].not();
        }
        let mut residual = tau;
        // Lanes still in the passes (the reference's loop has not broken for them).
        let mut active = M::splat(true);
        for _pass in 0..3 {
            self.solve(residual, &free, active, &mut f);
            let mut changed = M::splat(false);
            for i in 0..n {
                if self.zones[i].is_empty() {
                    continue;
                }
                let nonzero = f[i][0].ne(V::zero()).or(f[i][1].ne(V::zero()));
                let consider = active.and(free[i]).and(nonzero);
                if !consider.any() {
                    continue;
                }
                let (hit, p) = self.project(i, f[i], consider);
                f[i] = [hit.select(p[0], f[i][0]), hit.select(p[1], f[i][1])];
                free[i] = free[i].and(hit.not());
                changed = changed.or(hit);
            }
            active = active.and(changed);
            if !active.any() {
                break;
            }
            residual = tau;
            for i in 0..n {
                let frozen = active.and(free[i].not());
                let (lx, ly) = self.lever[i];
                let [fx, fy] = f[i];
                residual[0] = frozen.select(residual[0] - fx, residual[0]);
                residual[1] = frozen.select(residual[1] - fy, residual[1]);
                residual[2] = frozen.select(residual[2] - (lx * fy - ly * fx), residual[2]);
            }
        }
        // The reference projects once more after the passes; that changes nothing a pass left
        // (a free force was judged outside every zone in the lane's last pass, a frozen one lies
        // on an edge, which no zone holds, and a zero force stays zero), so it is not repeated.
        f
    }

    /// Least squares over each lane's free thrusters, f = T^T (T T^T)^-1 tau, written to the
    /// free thrusters of the `active` lanes whose normal matrix is not singular.
    #[inline(always)]
    fn solve(&self, tau: [V; 3], free: &[M; MAX_THRUSTERS], active: M, f: &mut Forces) {
        let n = self.lever.len();
        let all_free = (0..n).all(|i| !free[i].not().any());
        let (a, det) = if all_free {
            let (a, d) = self.all_free;
            (a.map(|row| row.map(V::splat)), V::splat(d))
        } else {
            let a = self.normal(free);
            (a, det3(&a))
        };
        let ok = active.and(det.abs().lt(V::splat(1e-300)).not());
        if !ok.any() {
            return;
        }
        let safe = ok.select(det, V::splat(1.0));
        let mut lambda = [V::zero(); 3];
        for (c, l) in lambda.iter_mut().enumerate() {
            let mut m = a;
            for r in 0..3 {
                m[r][c] = tau[r];
            }
            *l = det3(&m) / safe;
        }
        for i in 0..n {
            let w = ok.and(free[i]);
            let (lx, ly) = self.lever[i];
            f[i][0] = w.select(lambda[0] - ly * lambda[2], f[i][0]);
            f[i][1] = w.select(lambda[1] + lx * lambda[2], f[i][1]);
        }
    }

    /// T T^T over each lane's free thrusters, regularised as the reference's `normal_matrix`:
    /// the same sums in the same order, less the products that are zero (the columns (1, 0,
    /// -ly) and (0, 1, lx) have one zero each, and adding a zero leaves a sum's bits as they
    /// are), and the symmetric half copied; a thruster not free adds nothing.
    #[inline(always)]
    fn normal(&self, free: &[M; MAX_THRUSTERS]) -> [[V; 3]; 3] {
        let (mut xx, mut yy, mut xn, mut yn, mut nn) = (V::zero(), V::zero(), V::zero(), V::zero(), V::zero());
        let add = |sum: &mut V, on: M, v: f64| *sum = on.select(*sum + V::splat(v), *sum);
        for (i, &(lx, ly)) in self.lever.iter().enumerate() {
            let on = free[i];
            // (1, 0, -ly) (1, 0, -ly)^T, then (0, 1, lx) (0, 1, lx)^T.
            add(&mut xx, on, 1.0);
            add(&mut xn, on, -ly);
            add(&mut nn, on, ly * ly);
            add(&mut yy, on, 1.0);
            add(&mut yn, on, lx);
            add(&mut nn, on, lx * lx);
        }
        let eps = V::splat(1e-12);
        [[xx + eps, V::zero(), xn], [V::zero(), yy + eps, yn], [xn, yn, nn + eps]]
    }

    /// Where thruster `i`'s force `f` points into one of its zones (the first that holds it,
    /// in the reference's order), among the `consider` lanes: the force projected onto that
    /// zone's nearest edge, keeping its component along the edge (none against it, and
    /// nothing where the edge is in another zone). A zero force is in no zone.
    #[inline(always)]
    fn project(&self, i: usize, f: [V; 2], consider: M) -> (M, [V; 2]) {
        let mut hit = M::splat(false);
        let mut p = [V::zero(); 2];
        let norm = (f[0] * f[0] + f[1] * f[1]).sqrt();
        let nonzero = norm.gt(V::zero());
        for zone in &self.zones[i] {
            let (ca, sa) = zone.axis;
            let along_axis = f[0] * ca + f[1] * sa;
            let inside = along_axis.gt(norm * zone.cos_inside).and(nonzero);
            let new = consider.and(inside).and(hit.not());
            if !new.any() {
                continue;
            }
            let z = &zone.form;
            // The side of the centre: the sign of axis x f (at or above: the reference's
            // wrap(az - centre) >= 0).
            let above = (f[1] * ca - f[0] * sa).lt(V::zero()).not();
            let c = above.select(V::splat(z.edge[1].0), V::splat(z.edge[0].0));
            let s = above.select(V::splat(z.edge[1].1), V::splat(z.edge[0].1));
            let keep = above.select(
                V::splat(if z.edge_blocked[1] { 0.0 } else { 1.0 }),
                V::splat(if z.edge_blocked[0] { 0.0 } else { 1.0 }),
            );
            let along = (f[0] * c + f[1] * s).max(V::zero());
            let blocked = keep.eq(V::zero());
            let q = [
                blocked.select(V::zero(), along * c),
                blocked.select(V::zero(), along * s),
            ];
            p = [new.select(q[0], p[0]), new.select(q[1], p[1])];
            hit = hit.or(new);
        }
        (hit, p)
    }
}

/// The determinant of a 3 x 3 matrix per lane, in the reference's (`allocation::det3`) order.
#[inline(always)]
fn det3(m: &[[V; 3]; 3]) -> V {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::allocation::{Allocation, KeepOut};
    use crate::model::lanes::simd::LANES;
    use crate::model::thrusters::Thruster;

    /// The drillship's layout at model scale (about the CG): bow and stern groups of three
    /// with the paper's keep-out zones (+-15 deg), caps of 20 N.
    fn allocator() -> Allocator {
        let t = |x: f64, y: f64| Thruster {
            x,
            y,
            bollard_k: 0.035,
            max_thrust: 20.0,
            rated_thrust: 20.0,
            diameter: 0.125,
            rpm_time_constant: 0.16,
            azimuth_rate: 1.1,
        };
        let thrusters = [
            t(2.156, 0.0),
            t(1.584, -0.33),
            t(1.584, 0.33),
            t(-1.203, 0.0),
            t(-1.775, -0.33),
            t(-1.775, 0.33),
        ];
        let zones = KeepOut::for_groups(&thrusters, &[vec![0, 1, 2], vec![3, 4, 5]], 15f64.to_radians());
        Allocator::new(&thrusters, zones)
    }

    /// Demands in every direction and of every size up to beyond the caps, some lanes with one
    /// or two thrusters failed: each lane's forces are the reference allocator's to rounding
    /// (the cap applied as `allocate_without` applies it), and zones are hit often.
    #[test]
    fn each_lane_is_the_reference_allocation() {
        let a = allocator();
        let lanes = LaneAllocator::new(&a);
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut projected, mut worst) = (0, 0.0f64);
        for round in 0..200 {
            let mut tau = [V::zero(); 3];
            let mut excluded = [M::splat(false); MAX_THRUSTERS];
            let mut masks = [0u32; LANES];
            for lane in 0..LANES {
                let (size, dir) = (150.0 * next(), 2.0 * std::f64::consts::PI * next());
                tau[0].0[lane] = size * dir.cos();
                tau[1].0[lane] = size * dir.sin();
                tau[2].0[lane] = 60.0 * (next() - 0.5);
                if round % 3 == 1 {
                    masks[lane] = 1 << (lane % 6);
                } else if round % 3 == 2 {
                    masks[lane] = (1 << (lane % 6)) | (1 << ((lane + 2) % 6));
                }
                for t in crate::model::failed_thrusters(masks[lane]) {
                    excluded[t].0[lane] = u64::MAX;
                }
            }
            let f = lanes.forces(tau, &excluded);
            for lane in 0..LANES {
                let mut out = Allocation::default();
                let demand = tau.map(|v| v.0[lane]);
                a.allocate_without(demand, &[0.0; 6], masks[lane], &mut out);
                for i in 0..6 {
                    let (fx, fy) = (f[i][0].0[lane], f[i][1].0[lane]);
                    let norm = (fx * fx + fy * fy).sqrt();
                    let thrust = norm.min(lanes.cap(i));
                    let d = (thrust - out.thrust[i]).abs();
                    worst = worst.max(d);
                    assert!(
                        d <= 1e-9 * 20.0,
                        "round {round} lane {lane} thruster {i}: {thrust} vs {}",
                        out.thrust[i]
                    );
                    if out.thrust[i] > 1e-6 {
                        let az = fy.atan2(fx);
                        let e = crate::model::thrusters::wrap(az - out.azimuth[i]).abs();
                        assert!(e <= 1e-9, "round {round} lane {lane} thruster {i}: azimuth off by {e}");
                        let inside = a
                            .keepouts()
                            .iter()
                            .any(|k| k.thruster == i && k.contains(out.azimuth[i]));
                        assert!(!inside, "the reference left thruster {i} in a zone");
                    }
                    if masks[lane] >> i & 1 == 1 {
                        assert_eq!(thrust, 0.0, "failed thruster {i} given thrust");
                    }
                }
                projected += a
                    .keepouts()
                    .iter()
                    .filter(|k| {
                        let off = crate::model::thrusters::wrap(out.azimuth[k.thruster] - k.centre).abs();
                        out.thrust[k.thruster] > 1e-6 && (off - k.half_width).abs() < 1e-6
                    })
                    .count();
            }
        }
        assert!(
            projected > 100,
            "too few forces on a zone's edge ({projected}) to test the projection"
        );
        eprintln!(
            "worst thrust difference {worst:.2e} N over {} allocations, {projected} on an edge",
            200 * LANES
        );
    }
}
