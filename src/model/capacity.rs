//! Capacity-optimal static allocation (docs/physics.md section 11): the largest multiple alpha of a
//! demand tau (N, N, N m, body axes) that the thrusters can deliver together, each within its
//! thrust cap and outside its keep-out zones. A static capability check holds where alpha >= 1.
//!
//! Each thruster's allowed forces are a disk of radius T_max less its forbidden sectors: a union
//! of sectors of at most 180 deg, each convex. Every sector is the polygon inscribed in its arc
//! (chords of at most [`MAX_CHORD_DEG`], so at most 0.1% inside the circle) and the two rays that
//! bound it. With several sectors, one binary per sector chooses which one the thruster uses (the
//! disjunctive convex-hull formulation, exact for a union of polytopes); the mixed-integer
//! programme is solved by `microlp`, a maintained pure-Rust LP/MILP solver (branch and bound), so
//! the tool still needs only a Rust toolchain.

use std::f64::consts::{PI, TAU};

use microlp::{ComparisonOp, OptimizationDirection, Problem};

use super::allocation::KeepOut;
use super::thrusters::Thruster;

/// The largest chord of the inscribed polygons (deg): the polygon reaches cos(2.5 deg) = 99.90%
/// of the circle.
pub const MAX_CHORD_DEG: f64 = 5.0;

/// The allowed azimuth arcs [start, start + length] of one thruster (rad), each at most pi long.
fn allowed_arcs(thruster: usize, keepouts: &[KeepOut]) -> Vec<(f64, f64)> {
    let mut forbidden: Vec<(f64, f64)> = keepouts
        .iter()
        .filter(|k| k.thruster == thruster && k.half_width > 0.0)
        .map(|k| ((k.centre - k.half_width).rem_euclid(TAU), 2.0 * k.half_width))
        .collect();
    if forbidden.is_empty() {
        // The whole disk: one convex polygon, no sector bounds.
        return vec![(0.0, TAU)];
    }
    // Walk the circle from the end of one forbidden sector to the start of the next.
    forbidden.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = forbidden.len();
    let mut arcs = Vec::new();
    for i in 0..n {
        let (s, len) = forbidden[i];
        let end = s + len;
        let next = forbidden[(i + 1) % n].0 + if i + 1 == n { TAU } else { 0.0 };
        if next > end {
            arcs.push((end.rem_euclid(TAU), next - end));
        }
    }
    // Pieces of at most pi, each convex with the origin.
    arcs.into_iter()
        .flat_map(|(start, len)| {
            let pieces = (len / PI).ceil().max(1.0) as usize;
            let piece = len / pieces as f64;
            (0..pieces).map(move |p| (start + p as f64 * piece, piece))
        })
        .collect()
}

/// The largest alpha >= 0 for which the thrusters deliver alpha tau (0 when none; capped at
/// `alpha_max`), each within its cap and outside its keep-out zones.
pub fn capacity_multiple(thrusters: &[Thruster], keepouts: &[KeepOut], tau: [f64; 3], alpha_max: f64) -> f64 {
    if thrusters.is_empty() {
        return 0.0;
    }
    // Round-off residues (1e-30 N of sway in a head sea) make the solver's pivots fail: a
    // component below 1e-9 of the largest is zero.
    let largest = tau.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let tau = tau.map(|v| if v.abs() < 1e-9 * largest { 0.0 } else { v });
    let mut p = Problem::new(OptimizationDirection::Maximize);
    let alpha = p.add_var(1.0, (0.0, alpha_max));
    let mut sums: [Vec<(microlp::Variable, f64)>; 3] =
        [vec![(alpha, -tau[0])], vec![(alpha, -tau[1])], vec![(alpha, -tau[2])]];
    for (i, t) in thrusters.iter().enumerate() {
        let arcs = allowed_arcs(i, keepouts);
        let full = arcs.len() == 1 && arcs[0].1 >= TAU - 1e-12;
        let mut choices = Vec::new();
        for &(start, len) in &arcs {
            let fx = p.add_var(0.0, (-t.max_thrust, t.max_thrust));
            let fy = p.add_var(0.0, (-t.max_thrust, t.max_thrust));
            // Fixed at 1 for a thruster with one sector: no branching needed.
            let z = if arcs.len() == 1 {
                p.add_var(0.0, (1.0, 1.0))
            } else {
                p.add_binary_var(0.0)
            };
            choices.push((z, 1.0));
            let chords = (len.to_degrees() / MAX_CHORD_DEG).ceil().max(1.0) as usize;
            let step = len / chords as f64;
            for c in 0..chords {
                let mid = start + (c as f64 + 0.5) * step;
                // cos(mid) fx + sin(mid) fy <= T cos(step / 2) z
                p.add_constraint(
                    [
                        (fx, mid.cos()),
                        (fy, mid.sin()),
                        (z, -t.max_thrust * (step / 2.0).cos()),
                    ],
                    ComparisonOp::Le,
                    0.0,
                );
            }
            if !full {
                // Left of the ray at `start`, right of the ray at `start + len`.
                let end = start + len;
                p.add_constraint([(fx, -start.sin()), (fy, start.cos())], ComparisonOp::Ge, 0.0);
                p.add_constraint([(fx, end.sin()), (fy, -end.cos())], ComparisonOp::Ge, 0.0);
            }
            sums[0].push((fx, 1.0));
            sums[1].push((fy, 1.0));
            sums[2].push((fy, t.x));
            sums[2].push((fx, -t.y));
        }
        p.add_constraint(choices, ComparisonOp::Eq, 1.0);
    }
    for s in sums {
        p.add_constraint(s, ComparisonOp::Eq, 0.0);
    }
    match p.solve() {
        Ok(microlp::SolveOutcome::Solution(s)) => s.objective(),
        // Infeasible, or stopped without an assignment: nothing can be shown to hold.
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thruster(x: f64, y: f64, cap: f64) -> Thruster {
        Thruster {
            x,
            y,
            bollard_k: 1.0,
            max_thrust: cap,
            rated_thrust: cap,
            diameter: 1.0,
            rpm_time_constant: 1.0,
            azimuth_rate: 1.0,
        }
    }

    /// Hand values: n thrusters on the centreline meet a pure sway demand up to n T_max (all
    /// abeam), and a pure yaw moment up to sum |x_i| T_max.
    #[test]
    fn capacity_of_simple_layouts_matches_hand_values() {
        let ts = [
            thruster(10.0, 0.0, 2.0),
            thruster(-10.0, 0.0, 2.0),
            thruster(0.0, 0.0, 2.0),
        ];
        let a = capacity_multiple(&ts, &[], [0.0, 1.0, 0.0], 1e3);
        assert!((a - 6.0).abs() < 6.0 * 1e-3, "{a}");
        let a = capacity_multiple(&ts, &[], [0.0, 0.0, 1.0], 1e3);
        assert!((a - 40.0).abs() < 40.0 * 1e-3, "{a}");
        // A keep-out zone around abeam (90 deg +- 30 deg) on the forward thruster: at the zone's
        // edge it gives T sin 60 = T cos 30 of sway and T/2 of surge; the yaw balance holds the aft
        // thruster to the same sway, and it takes the surge back (|(-1, 1.732)| = 2 = T): so
        // 2 T cos 30 + T.
        let ko = [KeepOut {
            thruster: 0,
            centre: PI / 2.0,
            half_width: 30f64.to_radians(),
        }];
        let a = capacity_multiple(&ts, &ko, [0.0, 1.0, 0.0], 1e3);
        let expect = 2.0 + 4.0 * 30f64.to_radians().cos();
        assert!((a - expect).abs() < expect * 2e-3, "{a} vs {expect}");
        // Removing a thruster never raises the capacity.
        let fewer = capacity_multiple(&ts[..2], &[], [0.0, 1.0, 0.0], 1e3);
        assert!(fewer <= 6.0 + 1e-9 && (fewer - 4.0).abs() < 4e-3, "{fewer}");
    }

    #[test]
    fn allowed_arcs_leave_out_the_zones_in_pieces_of_at_most_pi() {
        let ko = [KeepOut {
            thruster: 0,
            centre: 0.0,
            half_width: 0.5,
        }];
        let arcs = allowed_arcs(0, &ko);
        let total: f64 = arcs.iter().map(|a| a.1).sum();
        assert!((total - (TAU - 1.0)).abs() < 1e-12);
        assert!(arcs.iter().all(|a| a.1 <= PI + 1e-12));
        assert!((arcs[0].0 - 0.5).abs() < 1e-12);
        assert_eq!(allowed_arcs(1, &ko), vec![(0.0, TAU)]);
    }
}
