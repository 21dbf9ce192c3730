"""The 1:40 drillship's own hydrodynamic database, computed with Capytaine from its particulars.

A parametric hull at full scale (paper Table 3: waterline length 202 m and beam 45 m exact, draft
12 m, no trim): wall-sided sections with a flat bottom and a bilge radius r, the half-breadth
b(x) = B/2 (1 - xi^n) over a bow entrance of length Le_bow and a stern run of length Le_stern
(xi = 0 at the end of the parallel body, 1 at the stem or stern post). r, Le_bow and Le_stern are
solved so that the mesh's displaced volume, wetted surface and centre of buoyancy equal the
paper's displacement (99,843 t at rho 1,025), wetted surface (13,282 m^2) and LCG (Table 24:
96.64 m from the AP, i.e. 4.42 m aft of midships), so the hull floats level.

Mass properties (Table 24): KG 12.8 m (z_G = +0.8 m above the waterline), k_yy = k_zz = 53.52 m;
k_xx is chosen so the free roll period is the decay test's 12.4 s (Table 25).

Computed: radiation and diffraction at zero speed, deep water, headings 0-180 deg every 15 deg
(the port-starboard mirror gives the rest), wave frequencies 0.20-1.50 rad/s at full scale
(model-scale periods 0.65-5.0 s; the paper's spectra have Tp 1.5 s MS, 9.5 s FS, and its regular
waves 7.8-15.7 s FS), the zero- and infinite-frequency added mass, the irregular-frequency
removal Capytaine offers (a lid on the interior free surface), the RAOs
(capytaine.post_pro.rao) and the far-field mean drift (far_field_mean_drift_force, Maruo /
Newman momentum). The mesh is checked for convergence at two resolutions: the mean drift force in
the paper's head, quartering and beam seas (JONSWAP Hs 3.68 m, Tp 9.5 s, gamma 3.3, FS) must agree
within 5%.

A second hull, `--shape rounded-flare` (default OUT data/hydro/drillship-rounded-flare.nc), is
meshed from the same particulars with what the first lacks: rounded entrances, whose waterline
meets the stem and the stern post square to the centreline (b = B/2 (1 - xi^n)^(1/2), a
super-ellipse, where the first has a knife edge with b = B/2 (1 - xi^n)), and bow flare, the
sections' sides leaning out towards the waterline by an angle growing from 0 at the end of the
parallel body to FLARE_DEG at the stem (the half-breadth at depth d below the waterline is
b - d tan(phi), the section scaled to it). Flare above the waterline is invisible to linear
potential flow on the mean wetted surface; what it changes here is the underwater form that
carries it. The same three constraints are solved for (volume, wetted surface, LCB).

Writes OUT (default data/hydro/drillship.nc) and OUT.json (particulars as meshed, convergence,
run time). Run: python tools/capytaine/drillship.py [OUT] [--quick] [--shape knife|rounded-flare]
(--quick: coarse meshes and few frequencies, to try the script; not a database to ship.)
"""
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

import capytaine as cpt
from capytaine.io.xarray import save_dataset_as_netcdf

import hull as hull_tool  # tools/capytaine/hull.py: the solve, the dataset dpmc reads, the inertia

RHO, G = 1025.0, 9.81
LWL, BEAM, DRAFT = 202.0, 45.0, 12.0  # Table 3 (m)
VOLUME = 99843.0 / 1.025  # Table 3 displacement (t) at rho 1.025 t/m^3 -> m^3
WETTED = 13282.0  # Table 3 (m^2)
LCB = 96.64 - LWL / 2  # Table 24 LCG from the AP, about midships of the waterline (m)
Z_G = 12.8 - DRAFT  # Table 24 KG, above the waterline (m)
K_YY = 53.52  # Table 24 (m); k_zz = k_yy (paper Section 4.2.2)
ROLL_PERIOD = 12.4  # Table 25, free decay (s)
ENTRANCE_EXPONENT = 2.5
# The second hull (--shape rounded-flare): bow flare at the stem, degrees from the vertical. An
# ASSUMPTION: drillship bows carry 15-30 deg of flare at the waterline near the stem; 20 deg is
# the middle, and the sides are vertical over the parallel body as in the first hull.
FLARE_DEG = 20.0
SHAPES = ("knife", "rounded-flare")
SHAPE = "knife"  # set by main() from --shape
HEADINGS_DEG = np.arange(0.0, 181.0, 15.0)


def waterline(xi):
    """Half-breadth over B/2 at entrance fraction xi (0 at the parallel body, 1 at the stem)."""
    knife = 1 - xi**ENTRANCE_EXPONENT
    return np.sqrt(np.maximum(knife, 0.0)) if SHAPE == "rounded-flare" else knife


def stations(le_bow, le_stern, nx):
    """Station positions x (m, from midships, + forward), waterline half-breadths b(x) (m) and
    the sides' flare tan(phi(x)) (0 for the first hull; growing with xi over the bow entrance)."""
    x = np.linspace(-LWL / 2, LWL / 2, nx + 1)
    # Stations clustered towards the ends, where the entrances curve.
    x = 0.35 * LWL / 2 * np.sin(np.pi / 2 * x / (LWL / 2)) + 0.65 * x
    half_b = np.full_like(x, BEAM / 2)
    flare = np.zeros_like(x)
    bow = x > LWL / 2 - le_bow
    stern = x < -LWL / 2 + le_stern
    xi_bow = (x[bow] - (LWL / 2 - le_bow)) / le_bow
    half_b[bow] *= waterline(xi_bow)
    half_b[stern] *= waterline(((-LWL / 2 + le_stern) - x[stern]) / le_stern)
    if SHAPE == "rounded-flare":
        flare[bow] = np.tan(np.radians(FLARE_DEG)) * xi_bow
    # The flared side may not cross the centreline above the keel: at most 80% of b lost there.
    flare = np.minimum(flare, 0.8 * np.maximum(half_b, 0.0) / DRAFT)
    return x, np.maximum(half_b, 0.0), flare


def half_lid(le_bow, le_stern, nx, nl, z):
    """The starboard half of the interior free surface at depth z (irregular frequencies), normals down."""
    x, half_b, flare = stations(le_bow, le_stern, nx)
    half_b = half_b - flare * abs(z)
    verts = [(xi, -b * j / nl, z) for xi, b in zip(x, half_b) for j in range(nl + 1)]
    faces = [[i * (nl + 1) + j, (i + 1) * (nl + 1) + j, (i + 1) * (nl + 1) + j + 1, i * (nl + 1) + j + 1]
             for i in range(nx) for j in range(nl)]
    return cpt.Mesh(vertices=np.array(verts), faces=faces, name="drillship_lid_half")


def half_hull(r, le_bow, le_stern, nx, ng):
    """Vertices and quads of the starboard half (y <= 0), normals out of the hull."""
    x, half_b, flare = stations(le_bow, le_stern, nx)
    verts = []
    for xi, b, t in zip(x, half_b, flare):
        re = min(r, b, DRAFT)
        flat, arc, side = b - re, np.pi * re / 2, DRAFT - re
        girth = flat + arc + side
        for s in np.linspace(0.0, 1.0, ng + 1) * girth if girth > 0 else np.zeros(ng + 1):
            if s <= flat:
                y, z = s, -DRAFT
            elif s <= flat + arc:
                a = (s - flat) / re if re > 0 else 0.0
                y, z = flat + re * np.sin(a), -DRAFT + re * (1 - np.cos(a))
            else:
                y, z = b, -DRAFT + re + (s - flat - arc)
            if b > 0:  # flare: the side at depth -z is b - |z| tan(phi); the section scaled to it
                y *= 1 - t * (-z) / b
            verts.append((xi, -y, z))
    verts = np.array(verts)
    faces = []
    for i in range(nx):
        for j in range(ng):
            a, b = i * (ng + 1) + j, (i + 1) * (ng + 1) + j
            q = verts[[a, b, b + 1, a + 1]]
            n = np.cross(q[1] - q[0], q[2] - q[0])
            size = np.linalg.norm(q[2] - q[0])
            if np.linalg.norm(n) > 0 and abs(np.dot(q[3] - q[0], n / np.linalg.norm(n))) > 1e-4 * size:
                faces += [[a, b, b + 1, b + 1], [a, b + 1, a + 1, a + 1]]  # a twisted quad (the entrances): two flat triangles
            else:
                faces.append([a, b, b + 1, a + 1])
    # A face in the plane of symmetry (at the stem or stern post) is not hull surface.
    faces = [f for f in faces if np.abs(verts[f, 1]).max() > 1e-3]
    return verts, faces


def hull(params, nx, ng):
    v, f = half_hull(*params, nx, ng)
    half = cpt.Mesh(vertices=v, faces=f, name="drillship_half")
    if half.volume < 0:  # orientation: normals into the water
        half = cpt.Mesh(vertices=v, faces=[[q[0], q[3], q[2], q[1]] if q[2] != q[3] else [q[0], q[2], q[1], q[1]] for q in f], name="drillship_half")
    return half


def fit_shape(nx, ng):
    """r, Le_bow, Le_stern so that volume, wetted surface and LCB are Table 3's / Table 24's."""
    def residual(p):
        m = cpt.ReflectionSymmetricMesh(half=hull(p, nx, ng), plane="xOz").merged()
        return [m.volume / VOLUME - 1, m.wet_surface_area / WETTED - 1, (m.center_of_buoyancy[0] - LCB) / LWL]
    sol = least_squares(residual, [1.5, 35.0, 30.0], bounds=([0.1, 5.0, 5.0], [DRAFT, 90.0, 90.0]), xtol=1e-10)
    return sol.x, residual(sol.x)


def body_for(params, nx, ng, k_xx):
    half = hull(params, nx, ng)
    mesh = cpt.ReflectionSymmetricMesh(half=half, plane="xOz")
    lid = cpt.ReflectionSymmetricMesh(half=half_lid(params[1], params[2], nx, max(ng // 2, 4), -0.05), plane="xOz")
    full = mesh.merged()
    cog = (full.center_of_buoyancy[0], 0.0, Z_G)
    body = cpt.FloatingBody(mesh=mesh, lid_mesh=lid, dofs=cpt.rigid_body_dofs(rotation_center=(0, 0, 0)),
                            center_of_mass=cog, name="drillship")
    # Capytaine 3.0.0's irregular-frequency warning check (first_irregular_frequency_estimate)
    # fails on a ReflectionSymmetricMesh (an IndexError in connected_components); it only decides
    # whether to print a warning, and the lid is there, so it is skipped.
    body.first_irregular_frequency_estimate = lambda g=G: np.inf
    mass = RHO * full.volume
    body.hydrostatic_stiffness = body.compute_hydrostatic_stiffness(rho=RHO, g=G)
    body.inertia_matrix = body.add_dofs_labels_to_matrix(hull_tool.rigid_inertia(mass, cog, (k_xx, K_YY, K_YY)))
    return body, full, mass


def solve(body, omega, with_waves=True):
    return hull_tool.solve(body, omega, HEADINGS_DEG, RHO, G, with_waves)


def roll_gyradius(params, nx, ng):
    """k_xx (m) giving the decay test's free roll period with the hull's added mass."""
    body, _, mass = body_for(params, nx, ng, 16.0)
    w = 2 * np.pi / ROLL_PERIOD
    a44 = float(solve(body, [w], with_waves=False).added_mass.sel(radiating_dof="Roll", influenced_dof="Roll").values.squeeze())
    c44 = float(body.hydrostatic_stiffness.sel(radiating_dof="Roll", influenced_dof="Roll"))
    i_g = c44 / w**2 - a44 - mass * Z_G**2  # about the CoG
    return float(np.sqrt(i_g / mass)), a44, c44


def jonswap(w, hs=3.68, tp=9.5, gamma=3.3):
    wp = 2 * np.pi / tp
    sig = np.where(w <= wp, 0.07, 0.09)
    s = 5 / 16 * hs**2 * wp**4 * w**-5 * np.exp(-1.25 * (wp / w) ** 4)
    s *= gamma ** np.exp(-((w - wp) ** 2) / (2 * sig**2 * wp**2))
    norm = (1 - 0.287 * np.log(gamma))
    return s * norm


def sea_drift(ds):
    """Mean drift (N, N m) in the paper's sea: 2 int S(w) D(w) dw, per heading and dof."""
    w = ds.omega.values
    out = {}
    for name, dof in (("drift_force_surge", "surge"), ("drift_force_sway", "sway"), ("drift_force_yaw", "yaw")):
        d = ds[name]
        diag = np.array([[float(np.real(d.isel(omega=i, wave_direction_k=b, wave_direction_l=b)))
                          for b in range(len(HEADINGS_DEG))] for i in range(len(w))])
        fine = np.linspace(w.min(), w.max(), 400)
        out[dof] = [float(np.trapezoid(2 * jonswap(fine) * np.interp(fine, w, diag[:, b]), fine))
                    for b in range(len(HEADINGS_DEG))]
    return out


def database(params, nx, ng, k_xx, omega):
    body, full, mass = body_for(params, nx, ng, k_xx)
    return hull_tool.database(body, omega, HEADINGS_DEG, RHO, G), body, full, mass


def main(out: Path, quick: bool) -> None:
    t0 = time.time()
    coarse, fine = ((40, 8), (60, 12)) if quick else ((70, 14), (100, 20))
    omega = np.round(np.arange(0.2, 1.501, 0.2 if quick else 0.05), 4)
    params, resid = fit_shape(*fine)
    r, le_bow, le_stern = params
    print(f"hull: bilge radius {r:.3f} m, bow entrance {le_bow:.2f} m, stern run {le_stern:.2f} m; "
          f"residuals (V, S, LCB/L) {np.round(resid, 6)}", flush=True)
    k_xx, a44, c44 = roll_gyradius(params, *fine)
    print(f"k_xx {k_xx:.2f} m for a {ROLL_PERIOD} s roll period (A44 {a44:.3e}, C44 {c44:.3e})", flush=True)
    results = {}
    for label, (nx, ng) in (("coarse", coarse), ("fine", fine)):
        t = time.time()
        ds, body, full, mass = database(params, nx, ng, k_xx, omega if label == "fine" else omega[::2])
        results[label] = {
            "panels": int(full.nb_faces), "lid_panels": int(body.lid_mesh.merged().nb_faces),
            "frequencies": int(np.isfinite(ds.omega.values).sum() - (ds.omega.values == 0).sum()),
            "seconds": round(time.time() - t, 1), "sea_drift": sea_drift(ds.sel(omega=ds.omega[np.isfinite(ds.omega) & (ds.omega > 0)])),
        }
        print(label, {k: v for k, v in results[label].items() if not k.startswith("sea_drift")}, flush=True)
        if label == "fine":
            final, final_body, final_mesh, final_mass = ds, body, full, mass
            # The same frequencies as the coarse mesh's, so the comparison is of the meshes alone.
            results["fine"]["sea_drift_coarse_grid"] = sea_drift(ds.sel(omega=omega[::2]))
    conv = {}
    for b in (12, 9, 6):  # head (180 deg), quartering (135 deg), beam (90 deg)
        for dof in ("surge", "sway", "yaw"):
            c, f = results["coarse"]["sea_drift"][dof][b], results["fine"]["sea_drift_coarse_grid"][dof][b]
            if abs(f) > 0.05 * max(abs(x) for x in results["fine"]["sea_drift"][dof]):  # not ~0 by symmetry
                conv[f"{dof} at {HEADINGS_DEG[b]:.0f} deg"] = {"coarse": c, "fine": f, "relative": abs(c - f) / abs(f)}
    worst = max(v["relative"] for v in conv.values())
    print(f"convergence (sea-weighted mean drift, coarse vs fine): worst {100 * worst:.2f}%", flush=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    final.attrs.update({
        "title": f"dpmc drillship-1to40 parametric hull ({SHAPE}), full scale (tools/capytaine/drillship.py)",
        "capytaine_version": cpt.__version__,
    })
    save_dataset_as_netcdf(out, final)
    c = final_body.hydrostatic_stiffness
    report = {
        "script": "tools/capytaine/drillship.py", "capytaine": cpt.__version__, "quick": quick,
        "hull": {"shape": SHAPE, "flare_at_stem_deg": FLARE_DEG if SHAPE == "rounded-flare" else 0.0,
                 "length_waterline_m": LWL, "beam_m": BEAM, "draft_m": DRAFT, "bilge_radius_m": r,
                 "bow_entrance_m": le_bow, "stern_run_m": le_stern, "entrance_exponent": ENTRANCE_EXPONENT,
                 "volume_m3": final_mesh.volume, "volume_target_m3": VOLUME,
                 "wetted_surface_m2": final_mesh.wet_surface_area, "wetted_surface_target_m2": WETTED,
                 "lcb_m": final_mesh.center_of_buoyancy[0], "lcb_target_m": LCB,
                 "kb_m": DRAFT + final_mesh.center_of_buoyancy[2],
                 "block_coefficient": final_mesh.volume / (LWL * BEAM * DRAFT),
                 "gm_t_m": float(c.sel(influenced_dof="Roll", radiating_dof="Roll")) / (final_mass * G),
                 "gm_l_m": float(c.sel(influenced_dof="Pitch", radiating_dof="Pitch")) / (final_mass * G)},
        "mass": {"mass_kg": final_mass, "z_g_m": Z_G, "k_xx_m": k_xx, "k_yy_m": K_YY, "k_zz_m": K_YY},
        "meshes": {k: {kk: vv for kk, vv in v.items() if not kk.startswith("sea_drift")} for k, v in results.items()},
        "convergence": conv, "convergence_worst": worst,
        "sea_drift_fine": results["fine"]["sea_drift"], "headings_deg": HEADINGS_DEG.tolist(),
        "file_bytes": out.stat().st_size, "run_seconds": round(time.time() - t0, 1),
    }
    Path(str(out) + ".json").write_text(json.dumps(report, indent=1))
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB) in {time.time() - t0:.0f} s", flush=True)
    if worst > 0.05 and not quick:
        sys.exit(f"mesh not converged: the sea-weighted drift differs by {100 * worst:.1f}% between resolutions")


if __name__ == "__main__":
    argv = sys.argv[1:]
    if "--shape" in argv:
        i = argv.index("--shape")
        if i + 1 >= len(argv) or argv[i + 1] not in SHAPES:
            sys.exit(f"--shape takes one of {', '.join(SHAPES)}")
        SHAPE = argv[i + 1]
        del argv[i:i + 2]
    args = [a for a in argv if not a.startswith("--")]
    default = "data/hydro/drillship.nc" if SHAPE == "knife" else f"data/hydro/drillship-{SHAPE}.nc"
    main(Path(args[0] if args else default), "--quick" in argv)
