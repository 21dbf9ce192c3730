// The time-domain simulation of one realisation per invocation: the WGSL mirror of
// src/model/sim.rs (see it and docs/physics.md for the physics and sources). f32 throughout; the
// wave and gust signals of every step come precomputed from fft.wgsl. Each dispatch advances every
// realisation by at most `steps_per_dispatch` steps, so no invocation loops anywhere near
// lavapipe's 65,535-iteration limit; the state lives in `states` between dispatches.
//
// The parameter layout is src/backend/gpu/layout.rs's, generated from it (checked by a naga test).

// The structs (Globals, Condition, State and their parts) and the constants MAX_THRUSTERS,
// ZONES_PER_THRUSTER, PAIRS_PER_THRUSTER, MAX_DELAY_STEPS and the slots Q_* and M_* are generated
// from src/backend/gpu/layout.rs (layout::wgsl_header) and prepended to this file.

const PI: f32 = 3.14159265358979;
const TWO_PI: f32 = 6.28318530717959;
const DEG: f32 = 57.29577951308232;

@group(0) @binding(0) var<uniform> g: Globals;
@group(0) @binding(1) var<storage, read> conditions: array<Condition>;
@group(0) @binding(2) var<storage, read_write> states: array<State>;
// The wave and gust signals of every step, from fft.wgsl: per realisation r and step n,
// [2 (r T + n)] = drift X, Y, N, elevation; [2 (r T + n) + 1] = WF motion x, y, psi, gust speed.
@group(0) @binding(3) var<storage, read> series: array<vec4<f32>>;

// The invocation's condition: read in place from the storage buffer (copying the whole struct
// into private memory would spill registers on real GPUs).
var<private> cid: u32;

// Observer state i (0..5) of axis a, flat in State.obs.
fn ob(s: ptr<function, State>, a: u32, i: u32) -> f32 {
    let j = a * 5u + i;
    return (*s).obs[j / 4u][j % 4u];
}

fn flat4(a: array<vec4<f32>, 19>, i: u32) -> f32 {
    return a[i / 4u][i % 4u];
}

fn wrap(a: f32) -> f32 {
    return a - TWO_PI * floor((a + PI) / TWO_PI);
}

fn rot(psi: f32, v: vec2<f32>) -> vec2<f32> {
    let s = sin(psi);
    let c = cos(psi);
    return vec2<f32>(c * v.x - s * v.y, s * v.x + c * v.y);
}

// Blendermann (1994) wind load for a relative wind `speed` from `angle`.
fn wind_coeff_load(speed: f32, angle: f32) -> vec3<f32> {
    let q = 0.5 * conditions[cid].air.rho * speed * speed;
    let gw = atan2(sin(angle), cos(angle));
    let side = sign(gw);
    let ga = abs(gw);
    var cx = 0.0;
    var cy = 0.0;
    var cn = 0.0;
    let n = u32(conditions[cid].wind.table_entries);
    if (n > 0u) {
        // Table: linear in angle, clamped (src/model/environment.rs WindTable::at).
        var k = 1u;
        for (var j = 1u; j < n - 1u; j = j + 1u) {
            if (conditions[cid].wind_table[j].x <= ga) {
                k = j + 1u;
            }
        }
        let t0 = conditions[cid].wind_table[k - 1u];
        let t1 = conditions[cid].wind_table[k];
        let f = clamp((ga - t0.x) / (t1.x - t0.x), 0.0, 1.0);
        let v = t0.yzw + f * (t1.yzw - t0.yzw);
        cx = v.x;
        cy = v.y;
        cn = v.z;
    } else {
        var cdl = conditions[cid].wind_cd.cd_longitudinal_stern;
        if (ga < PI / 2.0) {
            cdl = conditions[cid].wind_cd.cd_longitudinal_bow;
        }
        let s2 = sin(2.0 * ga);
        // CDl on the lateral-area basis in the denominator (WindCoefficients::load).
        let cdl_lateral = cdl * (conditions[cid].wind_geom.frontal_area / conditions[cid].wind_geom.lateral_area);
        let d = 1.0 - 0.5 * conditions[cid].wind_cd.delta * (1.0 - cdl_lateral / conditions[cid].wind_cd.cd_transverse) * s2 * s2;
        cx = -cdl * cos(ga) / d;
        cy = -conditions[cid].wind_cd.cd_transverse * sin(ga) / d;
        cn = (conditions[cid].wind_geom.lateral_centroid / conditions[cid].wind_geom.length_overall - 0.18 * (ga - PI / 2.0)) * cy;
    }
    return vec3<f32>(q * cx * conditions[cid].wind_geom.frontal_area, side * q * cy * conditions[cid].wind_geom.lateral_area, side * q * cn * conditions[cid].wind_geom.lateral_area * conditions[cid].wind_geom.length_overall);
}

fn wind_load(speed: f32, psi: f32, nu: vec3<f32>) -> vec3<f32> {
    if (conditions[cid].wind.present == 0.0) {
        return vec3<f32>(0.0);
    }
    let air = vec2<f32>(-speed * cos(conditions[cid].wind.direction), -speed * sin(conditions[cid].wind.direction));
    let a = rot(-psi, air);
    let rel = vec2<f32>(a.x - nu.x, a.y - nu.y);
    let v = length(rel);
    if (v == 0.0) {
        return vec3<f32>(0.0);
    }
    return wind_coeff_load(v, atan2(-rel.y, -rel.x));
}

fn relative_velocity(psi: f32, nu: vec3<f32>) -> vec3<f32> {
    if (conditions[cid].current.present == 0.0) {
        return nu;
    }
    let water = rot(-psi, vec2<f32>(-conditions[cid].current.speed * cos(conditions[cid].current.direction), -conditions[cid].current.speed * sin(conditions[cid].current.direction)));
    return vec3<f32>(nu.x - water.x, nu.y - water.y, nu.z);
}

// ITTC-57 friction in surge, cross-flow drag (8-point Gauss) in sway and yaw on the relative
// velocity; linear LF damping on the velocity over ground (as model::sim's hull_load).
fn hull_load(nu_r: vec3<f32>, nu: vec3<f32>) -> vec3<f32> {
    var drag = vec3<f32>(0.0);
    if (conditions[cid].current.present != 0.0 || nu_r.x != 0.0 || nu_r.y != 0.0 || nu_r.z != 0.0) {
        let re = max(abs(nu_r.x) * conditions[cid].drag.length / conditions[cid].drag.viscosity, 1e5);
        let lg = log2(re) * 0.30102999566 - 2.0;
        let cf = 0.075 / (lg * lg);
        let x = -0.5 * conditions[cid].drag.rho * (1.0 + conditions[cid].drag.form_factor) * cf * conditions[cid].drag.wetted_surface * nu_r.x * abs(nu_r.x);
        let half = 0.5 * conditions[cid].drag.length;
        let k = -0.5 * conditions[cid].drag.rho * conditions[cid].drag.draft * conditions[cid].drag.cross_flow_cd;
        var nodes = array<vec2<f32>, 8>(
            vec2<f32>(-0.9602898564975363, 0.10122853629037626),
            vec2<f32>(-0.7966664774136267, 0.22238103445337447),
            vec2<f32>(-0.525532409916329, 0.3137066458778873),
            vec2<f32>(-0.1834346424956498, 0.362683783378362),
            vec2<f32>(0.1834346424956498, 0.362683783378362),
            vec2<f32>(0.525532409916329, 0.3137066458778873),
            vec2<f32>(0.7966664774136267, 0.22238103445337447),
            vec2<f32>(0.9602898564975363, 0.10122853629037626),
        );
        var y = 0.0;
        var n = 0.0;
        for (var j = 0u; j < 8u; j = j + 1u) {
            let xs = nodes[j].x * half;
            let vl = nu_r.y + xs * nu_r.z;
            y = y + nodes[j].y * vl * abs(vl);
            n = n + nodes[j].y * xs * vl * abs(vl);
        }
        drag = vec3<f32>(x, k * y * half, k * n * half);
    }
    return drag - conditions[cid].damping.xyz * nu;
}

fn coriolis(nu: vec3<f32>, nu_r: vec3<f32>) -> vec3<f32> {
    let m = conditions[cid].body.mass;
    let rb = vec3<f32>(m * nu.y * nu.z, -m * nu.x * nu.z, 0.0);
    let ya = conditions[cid].added[1].y * nu_r.y + conditions[cid].added[1].z * nu.z;
    let xa = conditions[cid].added[0].x * nu_r.x;
    let am = vec3<f32>(ya * nu.z, -xa * nu.z, -(ya * nu_r.x) + xa * nu_r.y);
    return rb + am;
}

// ---- allocation (src/model/allocation.rs) ----

fn det3(a: mat3x3<f32>) -> f32 {
    return determinant(a);
}

fn zone_of(i: u32, az: f32) -> i32 {
    let nz = u32(conditions[cid].thrusters[i].zones);
    for (var k = 0u; k < nz; k = k + 1u) {
        let z = conditions[cid].zones[i * ZONES_PER_THRUSTER + k];
        if (abs(wrap(az - z.centre)) < z.half_width - 1e-6) {
            return i32(k);
        }
    }
    return -1;
}

fn project(i: u32, f: vec2<f32>) -> vec2<f32> {
    let az = atan2(f.y, f.x);
    let k = zone_of(i, az);
    if (k < 0) {
        return f;
    }
    let z = conditions[cid].zones[i * ZONES_PER_THRUSTER + u32(k)];
    var side = -1.0;
    if (wrap(az - z.centre) >= 0.0) {
        side = 1.0;
    }
    let edge = z.centre + side * z.half_width;
    let e = vec2<f32>(cos(edge), sin(edge));
    let along = max(dot(f, e), 0.0);
    if (zone_of(i, edge) >= 0) {
        return vec2<f32>(0.0);
    }
    return along * e;
}

struct Alloc {
    thrust: array<f32, 8>,
    azimuth: array<f32, 8>,
}

fn solve_free(tau: vec3<f32>, free: ptr<function, array<bool, 8>>, f: ptr<function, array<vec2<f32>, 8>>) {
    let n = conditions[cid].holding.thrusters;
    // A = sum over free thrusters of the columns (1, 0, -ly) and (0, 1, lx), outer products.
    var a = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    for (var i = 0u; i < n; i = i + 1u) {
        if (!(*free)[i]) {
            continue;
        }
        let lx = conditions[cid].thrusters[i].x;
        let ly = conditions[cid].thrusters[i].y;
        let c1 = vec3<f32>(1.0, 0.0, -ly);
        let c2 = vec3<f32>(0.0, 1.0, lx);
        a = a + mat3x3<f32>(c1 * c1.x, c1 * c1.y, c1 * c1.z) + mat3x3<f32>(c2 * c2.x, c2 * c2.y, c2 * c2.z);
    }
    a = a + mat3x3<f32>(vec3<f32>(1e-12, 0.0, 0.0), vec3<f32>(0.0, 1e-12, 0.0), vec3<f32>(0.0, 0.0, 1e-12));
    let d = det3(a);
    if (abs(d) < 1e-30) {
        return;
    }
    // Cramer's rule (A is symmetric, so columns and rows agree).
    let l0 = det3(mat3x3<f32>(tau, a[1], a[2])) / d;
    let l1 = det3(mat3x3<f32>(a[0], tau, a[2])) / d;
    let l2 = det3(mat3x3<f32>(a[0], a[1], tau)) / d;
    for (var i = 0u; i < n; i = i + 1u) {
        if ((*free)[i]) {
            (*f)[i] = vec2<f32>(l0 - conditions[cid].thrusters[i].y * l2, l1 + conditions[cid].thrusters[i].x * l2);
        }
    }
}

// The allocation over every thruster but the `excluded` ones (bit i set for thruster i: failed
// thrusters the DP knows of; none: 0), Allocator::allocate_without.
fn solve_allocation(tau: vec3<f32>, previous: array<f32, 8>, excluded: u32) -> Alloc {
    let n = conditions[cid].holding.thrusters;
    var f: array<vec2<f32>, 8>;
    var free: array<bool, 8>;
    for (var i = 0u; i < MAX_THRUSTERS; i = i + 1u) {
        f[i] = vec2<f32>(0.0);
        free[i] = ((excluded >> i) & 1u) == 0u;
    }
    var residual = tau;
    for (var sweep = 0u; sweep < 3u; sweep = sweep + 1u) {
        solve_free(residual, &free, &f);
        var changed = false;
        for (var i = 0u; i < n; i = i + 1u) {
            if (free[i] && (f[i].x != 0.0 || f[i].y != 0.0) && zone_of(i, atan2(f[i].y, f[i].x)) >= 0) {
                f[i] = project(i, f[i]);
                free[i] = false;
                changed = true;
            }
        }
        if (!changed) {
            break;
        }
        residual = tau;
        for (var i = 0u; i < n; i = i + 1u) {
            if (!free[i]) {
                residual = residual - vec3<f32>(f[i].x, f[i].y, conditions[cid].thrusters[i].x * f[i].y - conditions[cid].thrusters[i].y * f[i].x);
            }
        }
    }
    var out: Alloc;
    for (var i = 0u; i < n; i = i + 1u) {
        let fi = project(i, f[i]);
        var t = length(fi);
        let cap = conditions[cid].thrusters[i].max_thrust;
        if (t > cap) {
            t = cap;
        }
        out.thrust[i] = t;
        if (t > 1e-9 * cap) {
            out.azimuth[i] = atan2(fi.y, fi.x);
        } else {
            out.azimuth[i] = previous[i];
        }
    }
    return out;
}

// Lehn's recovery of the Dang & Laheij factor.
fn interaction_factor(t: f32, phi_deg: f32) -> f32 {
    let p3 = pow(abs(phi_deg), 3.0);
    return t + (1.0 - t) * p3 / (130.0 / (t * t * t) + p3);
}

// Running maximum m.
fn keep_max(s: ptr<function, State>, m: u32, value: f32) {
    (*s).maxima[m / 4u][m % 4u] = max((*s).maxima[m / 4u][m % 4u], value);
}

// Kahan-compensated sum of thruster i's utilisation, and its peak.
fn accumulate_utilisation(s: ptr<function, State>, i: u32, u: f32) {
    let j = 2u * i;
    let sum = (*s).thruster_utilisation[j / 4u][j % 4u];
    let comp = (*s).thruster_utilisation[(j + 1u) / 4u][(j + 1u) % 4u];
    let y = u - comp;
    let t = sum + y;
    (*s).thruster_utilisation[(j + 1u) / 4u][(j + 1u) % 4u] = (t - sum) - y;
    (*s).thruster_utilisation[j / 4u][j % 4u] = t;
    (*s).thruster_peak[i / 4u][i % 4u] = max((*s).thruster_peak[i / 4u][i % 4u], u);
}

// Kahan-compensated running sums of quantity q (shifted).
fn accumulate(s: ptr<function, State>, q: u32, value: f32) {
    let x = value - (*s).shift[q / 4u][q % 4u];
    var a = (*s).acc[q];
    let y1 = x - a.y;
    let t1 = a.x + y1;
    a.y = (t1 - a.x) - y1;
    a.x = t1;
    let y2 = x * x - a.w;
    let t2 = a.z + y2;
    a.w = (t2 - a.z) - y2;
    a.z = t2;
    (*s).acc[q] = a;
}

// ---- One step, in the named steps of model::sim::simulate (the same names, the same order).

// The measurement point, LF + WF (earth frame): the CG carried to the point by the heading,
// plus its WF motion rotated to the earth frame (model::sim::sense).
fn sense(eta: vec3<f32>, rmp: vec2<f32>, wf: vec3<f32>) -> vec3<f32> {
    let mp_lf = rot(eta.z, rmp);
    let wfe = rot(eta.z, wf.xy);
    return vec3<f32>(eta.x + mp_lf.x + wfe.x, eta.y + mp_lf.y + wfe.y, eta.z + wf.z);
}

// Mooring springs about the rest position, body axes (model::sim::mooring).
fn mooring(eta: vec3<f32>, rest: vec3<f32>) -> vec3<f32> {
    let k = conditions[cid].stiffness;
    let fe = vec2<f32>(-k.x * (eta.x - rest.x), -k.y * (eta.y - rest.y));
    let fb = rot(-eta.z, fe);
    return vec3<f32>(fb.x, fb.y, -k.z * eta.z);
}

// The sensed measurement: with the heading sensor's offset, delay_steps ago (a ring buffer
// filled with the first measurement) (DpLoop::delayed).
fn delayed(s: ptr<function, State>, meas: vec3<f32>, step: u32) -> vec3<f32> {
    let now = vec4<f32>(meas.x, meas.y, meas.z + conditions[cid].sensor.heading_offset, 0.0);
    let cap = u32(conditions[cid].sensor.delay_steps) + 1u;
    if (step == 0u) {
        for (var j = 0u; j < cap; j = j + 1u) {
            (*s).delay[j] = now;
        }
    }
    (*s).delay[step % cap] = now;
    return (*s).delay[(step + 1u) % cap].xyz;
}

// The control law: the LF state of the measurement point (Kalman update per axis, the yaw
// innovation wrapped; or with sensor.ideal_observer the true LF state of the point `rmp` of a
// vessel at `eta` with body velocities `nu`), PD(+I) on it in body axes less the wind
// feedforward ff, and the observer's time update with the demand in the earth frame
// (DpLoop::control). Returns the demand tau (body axes).
fn control(s: ptr<function, State>, sensed: vec3<f32>, eta: vec3<f32>, nu: vec3<f32>, rmp: vec2<f32>, ff: vec3<f32>, dt: f32) -> vec3<f32> {
    let ideal = conditions[cid].sensor.ideal_observer != 0.0;
    var pos: vec3<f32>;
    var vel: vec3<f32>;
    if (ideal) {
        let p = rot(eta.z, rmp);
        let v = rot(eta.z, vec2<f32>(nu.x - nu.z * rmp.y, nu.y + nu.z * rmp.x));
        pos = vec3<f32>(eta.x + p.x, eta.y + p.y, eta.z);
        vel = vec3<f32>(v.x, v.y, nu.z);
    } else {
        for (var a = 0u; a < 3u; a = a + 1u) {
            let b = a * 5u;
            var innov = sensed[a] - (ob(s, a, 1u) + ob(s, a, 2u));
            if (a == 2u) {
                innov = wrap(innov);
            }
            for (var i = 0u; i < 5u; i = i + 1u) {
                let j = b + i;
                (*s).obs[j / 4u][j % 4u] = (*s).obs[j / 4u][j % 4u] + conditions[cid].obs_gain[j / 4u][j % 4u] * innov;
            }
        }
        pos = vec3<f32>(ob(s, 0u, 2u), ob(s, 1u, 2u), ob(s, 2u, 2u));
        vel = vec3<f32>(ob(s, 0u, 3u), ob(s, 1u, 3u), ob(s, 2u, 3u));
    }
    let psi_hat = pos.z;
    let e2 = rot(-psi_hat, vec2<f32>(-pos.x, -pos.y));
    let e = vec3<f32>(e2.x, e2.y, wrap(-psi_hat));
    let v2 = rot(-psi_hat, vel.xy);
    let v = vec3<f32>(v2.x, v2.y, vel.z);
    var tau = vec3<f32>(0.0);
    for (var k = 0u; k < 3u; k = k + 1u) {
        if (conditions[cid].gain_i[k] > 0.0) {
            let bound = conditions[cid].integral_bound[k];
            (*s).integral[k] = clamp((*s).integral[k] + e[k] * dt, -bound, bound);
        }
        tau[k] = conditions[cid].stiffness[k] * e[k] - conditions[cid].gain_d[k] * v[k] + conditions[cid].gain_i[k] * (*s).integral[k] - ff[k];
    }
    if (!ideal) {
        let te2 = rot(psi_hat, tau.xy);
        let te = vec3<f32>(te2.x, te2.y, tau.z);
        for (var a = 0u; a < 3u; a = a + 1u) {
            let b = a * 5u;
            var x: array<f32, 5>;
            for (var i = 0u; i < 5u; i = i + 1u) {
                x[i] = (*s).obs[(b + i) / 4u][(b + i) % 4u];
            }
            for (var i = 0u; i < 5u; i = i + 1u) {
                var acc = 0.0;
                for (var j = 0u; j < 5u; j = j + 1u) {
                    acc = acc + flat4(conditions[cid].obs_phi, a * 25u + i * 5u + j) * x[j];
                }
                let gi = b + i;
                (*s).obs[gi / 4u][gi % 4u] = acc + conditions[cid].obs_gamma[gi / 4u][gi % 4u] * te[a];
            }
        }
    }
    return tau;
}

// Allocate the demand over the thrusters from their present azimuths (without the failed
// thrusters once the DP has detected their loss: flags.z the step, flags.w their mask) and record the
// commanded utilisations (DpLoop::allocate).
fn allocate(s: ptr<function, State>, tau: vec3<f32>, step: u32, recording: bool) -> Alloc {
    var prev: array<f32, 8>;
    for (var i = 0u; i < MAX_THRUSTERS; i = i + 1u) {
        prev[i] = (*s).azimuth[i / 4u][i % 4u];
    }
    var excluded = 0u;
    if (step >= (*s).flags.z) {
        excluded = (*s).flags.w;
    }
    let al = solve_allocation(tau, prev, excluded);
    for (var i = 0u; i < conditions[cid].holding.thrusters; i = i + 1u) {
        let u = al.thrust[i] / conditions[cid].thrusters[i].max_thrust;
        keep_max(s, M_UTILISATION, u);
        if (recording) {
            accumulate_utilisation(s, i, u);
        }
    }
    return al;
}

// Thruster i's loss factor on its bollard thrust: flat efficiencies, the inflow loss from its
// velocity through the water (nu_w relative to the water at the CG, wf_vel of the measurement
// point) and the interaction with upstream thrusters (model::thrusters).
fn thrust_factor(i: u32, az: array<f32, 8>, rps: f32, bollard: array<f32, 8>, nu_w: vec3<f32>, wf_vel: vec3<f32>, rmp: vec2<f32>) -> f32 {
    let kt_slope = conditions[cid].losses.inflow_kt_slope;
    var factor = conditions[cid].losses.uniform_efficiency * conditions[cid].losses.hull_efficiency;
    if (kt_slope != 0.0) {
        let tx = conditions[cid].thrusters[i].x;
        let ty = conditions[cid].thrusters[i].y;
        let vx = nu_w.x - nu_w.z * ty + wf_vel.x - wf_vel.z * (ty - rmp.y);
        let vy = nu_w.y + nu_w.z * tx + wf_vel.y + wf_vel.z * (tx - rmp.x);
        let n_d = rps * conditions[cid].thrusters[i].diameter;
        if (n_d > 0.0) {
            let j = clamp((vx * cos(az[i]) + vy * sin(az[i])) / n_d, -1.0, 1.0);
            factor = factor * max(1.0 - kt_slope * j, 0.0);
        }
    }
    if (conditions[cid].losses.interaction != 0.0) {
        let np = u32(conditions[cid].thrusters[i].pairs);
        for (var p = 0u; p < np; p = p + 1u) {
            let pr = conditions[cid].pairs[i * PAIRS_PER_THRUSTER + p];
            let up = u32(pr.upstream);
            if (bollard[up] <= 0.0) {
                continue;
            }
            let phi = wrap(az[up] + PI - pr.bearing) * DEG;
            factor = factor * interaction_factor(pr.axial_factor, phi);
        }
    }
    return factor;
}

// Step the thrusters toward the allocation (azimuth slew with the reversal rule, rpm lag) and
// record the azimuth travel and power proxy; then the delivered force after the losses, body
// axes (DpLoop::thrusters). nu_w and wf_vel are the inflow velocities (thrust_factor). From
// the failure step (flags.y) on, the failed thrusters (the mask flags.w) are stopped: no rpm, no thrust.
fn thrusters(s: ptr<function, State>, al_in: Alloc, step: u32, recording: bool, nu_w: vec3<f32>, wf_vel: vec3<f32>, rmp: vec2<f32>, dt: f32) -> vec3<f32> {
    let n_thr = conditions[cid].holding.thrusters;
    var al = al_in;
    var az: array<f32, 8>;
    var rps: array<f32, 8>;
    for (var i = 0u; i < MAX_THRUSTERS; i = i + 1u) {
        az[i] = (*s).azimuth[i / 4u][i % 4u];
        rps[i] = (*s).rps[i / 4u][i % 4u];
    }
    if (step >= (*s).flags.y) {
        for (var i = 0u; i < MAX_THRUSTERS; i = i + 1u) {
            if ((((*s).flags.w >> i) & 1u) == 1u) {
                rps[i] = 0.0;
                al.thrust[i] = 0.0;
            }
        }
    }
    var bollard: array<f32, 8>;
    var travel = 0.0;
    var power = 0.0;
    for (var i = 0u; i < n_thr; i = i + 1u) {
        let before = az[i];
        let k = conditions[cid].thrusters[i].bollard_k;
        let max_turn = conditions[cid].thrusters[i].azimuth_rate * dt;
        var delta = wrap(al.azimuth[i] - az[i]);
        if (abs(delta) > PI - 1e-6) {
            // An exact reversal: turn as the thruster's reversal side says, then alternate.
            if ((((*s).flags.x >> i) & 1u) != 0u) {
                delta = -PI;
            } else {
                delta = PI;
            }
            (*s).flags.x = (*s).flags.x ^ (1u << i);
        }
        var reduce = 1.0;
        if (abs(delta) <= max_turn) {
            az[i] = al.azimuth[i];
        } else {
            let turn = clamp(delta, -max_turn, max_turn);
            az[i] = wrap(az[i] + turn);
            if (conditions[cid].holding.slew_reduce != 0u) {
                reduce = max(cos(delta - turn), 0.0);
            }
        }
        let n_cmd = sqrt(al.thrust[i] * reduce / k);
        let lag = 1.0 - exp(-dt / conditions[cid].thrusters[i].rpm_time_constant);
        rps[i] = rps[i] + (n_cmd - rps[i]) * lag;
        bollard[i] = k * rps[i] * rps[i];
        travel = travel + abs(wrap(az[i] - before)) * DEG;
        power = power + pow(bollard[i], 1.5);
    }
    if (recording) {
        accumulate(s, Q_AZIMUTH_TRAVEL, travel);
        accumulate(s, Q_POWER, power);
    }
    var delivered = vec3<f32>(0.0);
    for (var i = 0u; i < n_thr; i = i + 1u) {
        let t = bollard[i] * thrust_factor(i, az, rps[i], bollard, nu_w, wf_vel, rmp);
        let fx = t * cos(az[i]);
        let fy = t * sin(az[i]);
        delivered = delivered + vec3<f32>(fx, fy, conditions[cid].thrusters[i].x * fy - conditions[cid].thrusters[i].y * fx);
    }
    for (var i = 0u; i < MAX_THRUSTERS; i = i + 1u) {
        (*s).azimuth[i / 4u][i % 4u] = az[i];
        (*s).rps[i / 4u][i % 4u] = rps[i];
    }
    return delivered;
}

// The loads besides the holding system's `hold`, body axes: wave drift, wind, current drag and
// linear damping, Coriolis, wave-drift damping (model::sim::loads).
fn loads(s: ptr<function, State>, drift: vec3<f32>, wind_speed: f32, psi: f32, nu: vec3<f32>, hold: vec3<f32>) -> vec3<f32> {
    let wl = wind_load(wind_speed, psi, nu);
    let nu_r = relative_velocity(psi, nu);
    let hull = hull_load(nu_r, nu);
    let cor = coriolis(nu, nu_r);
    let wdd0 = (*s).drift_damping[0];
    let wdd1 = (*s).drift_damping[1];
    let wdd = vec3<f32>(wdd0.x * nu.x + wdd0.y * nu.y, wdd0.z * nu.x + wdd0.w * nu.y, wdd1.x * nu.x + wdd1.y * nu.y);
    return drift + wl + hull + cor + hold + wdd;
}

// Semi-implicit Euler: nu += dt M^-1 f, then eta += dt R(psi) nu (model::sim::integrate).
fn integrate(s: ptr<function, State>, f: vec3<f32>, dt: f32) {
    let eta = (*s).eta.xyz;
    var nn = (*s).nu.xyz;
    for (var k = 0u; k < 3u; k = k + 1u) {
        nn[k] = nn[k] + dt * (conditions[cid].m_inv[k].x * f.x + conditions[cid].m_inv[k].y * f.y + conditions[cid].m_inv[k].z * f.z);
    }
    let vel = rot(eta.z, nn.xy);
    (*s).nu = vec4<f32>(nn, 0.0);
    (*s).eta = vec4<f32>(eta.x + dt * vel.x, eta.y + dt * vel.y, eta.z + dt * nn.z, 0.0);
}

// One recorded step: stationkeeping and delivered force, the measurement point and the wave
// elevation (model::sim::Record::step).
fn record(s: ptr<function, State>, station: vec3<f32>, delivered: vec3<f32>, meas: vec3<f32>, elevation: f32) {
    for (var k = 0u; k < 3u; k = k + 1u) {
        accumulate(s, Q_FORCE + k, -station[k]);
        accumulate(s, Q_DELIVERED + k, -delivered[k]);
    }
    accumulate(s, Q_POSITION_X, meas.x);
    accumulate(s, Q_POSITION_Y, meas.y);
    accumulate(s, Q_HEADING, meas.z * DEG);
    accumulate(s, Q_ELEVATION, elevation);
    keep_max(s, M_FORCE, length(station.xy));
    keep_max(s, M_RADIUS, length(meas.xy));
    keep_max(s, M_HEADING, abs(meas.z * DEG));
    keep_max(s, M_X, abs(meas.x));
    keep_max(s, M_Y, abs(meas.y));
    if (dot(meas.xy, meas.xy) > g.exceedance_radius2) {
        (*s).counters.w = (*s).counters.w + 1u;
    }
    (*s).counters.z = (*s).counters.z + 1u;
}

// The transient after a thruster failure (flags.y the failure step, rest.w the steps observed
// after it), a recorded step: the largest radius and the recovery time over the observed steps
// (Record::after_failure).
fn after_failure(s: ptr<function, State>, step: u32, meas: vec3<f32>, dt: f32) {
    if (step < (*s).flags.y || step - (*s).flags.y >= u32((*s).rest.w)) {
        return;
    }
    let r2 = dot(meas.xy, meas.xy);
    keep_max(s, M_AFTER_FAILURE, sqrt(r2));
    if (r2 > g.exceedance_radius2) {
        keep_max(s, M_RECOVERY, f32(step + 1u - (*s).flags.y) * dt);
    }
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = gid.x;
    if (r >= g.n_realisations) {
        return;
    }
    var s = states[r];
    cid = s.counters.y;
    let dt = g.dt;
    let end = min(s.counters.x + g.steps_per_dispatch, g.total_steps);
    let rmp = vec2<f32>(conditions[cid].body.mp_x, conditions[cid].body.mp_y);
    for (var step = s.counters.x; step < end; step = step + 1u) {
        // Wave and gust signals of this step (precomputed for the whole record by fft.wgsl).
        let sa = series[(r * g.total_steps + step) * 2u];
        let sb = series[(r * g.total_steps + step) * 2u + 1u];
        let wf = sb.xyz;
        var wind_speed = 0.0;
        if (conditions[cid].wind.present != 0.0) {
            wind_speed = max(conditions[cid].wind.speed + sb.w, 0.0);
        }
        let eta = s.eta.xyz;
        let nu = s.nu.xyz;
        let recording = step >= g.warm_steps;
        let meas = sense(eta, rmp, wf);
        var hold = vec3<f32>(0.0);
        var station = vec3<f32>(0.0);
        var delivered = vec3<f32>(0.0);
        if (conditions[cid].holding.dp == 0u) {
            hold = mooring(eta, s.rest.xyz);
            station = hold;
        } else {
            let sensed = delayed(&s, meas, step);
            var ff = vec3<f32>(0.0);
            if (conditions[cid].holding.wind_feedforward != 0u) {
                ff = wind_load(wind_speed, eta.z, nu);
            }
            let tau = control(&s, sensed, eta, nu, rmp, ff, dt);
            let al = allocate(&s, tau, step, recording);
            // Inflow velocities (model::sim::thruster_velocities): LF relative to the water, and
            // the WF velocity of the measurement point by backward difference.
            var wf_vel = vec3<f32>(0.0);
            var nu_w = nu;
            if (conditions[cid].losses.inflow_kt_slope != 0.0) {
                if (step > 0u) {
                    wf_vel = (wf - series[(r * g.total_steps + step - 1u) * 2u + 1u].xyz) / dt;
                }
                nu_w = relative_velocity(eta.z, nu);
            }
            delivered = thrusters(&s, al, step, recording, nu_w, wf_vel, rmp, dt);
            hold = delivered;
            station = tau;
        }
        integrate(&s, loads(&s, sa.xyz, wind_speed, eta.z, nu, hold), dt);
        if (recording) {
            record(&s, station, delivered, meas, sa.w);
            after_failure(&s, step, meas, dt);
        }
    }
    s.counters.x = end;
    states[r] = s;
}
