"""The derivation of the estimated medium two-stage launcher (issue 19's second vehicle).

Writes ``medium_two_stage_trajectory.toml`` (beside this file) and the base requirement set
``../filters/medium_two_stage_requirements.toml`` from the stated estimates below, through the
models the vehicle file's header describes (mass model, point-mass ascent, Abramson's slosh
analog, a free-free Euler-Bernoulli beam, the gain rule; the phase windows of the base set from
the vehicle with the workbench).  Nothing is fitted: change an estimate here and rerun.

    python models/vehicles/medium_two_stage_derivation.py           # write both files
    python models/vehicles/medium_two_stage_derivation.py --check   # exit 1 if they differ

``tests/studies/test_medium_two_stage_study.py`` runs the check.  docs/launch_vehicle_second.md.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import scipy.linalg

HERE = Path(__file__).resolve().parent
VEHICLE = HERE / "medium_two_stage_trajectory.toml"
REQUIREMENTS = HERE.parent / "filters" / "medium_two_stage_requirements.toml"

G0 = 9.80665
R = 1.85                                   # m, radius (3.7 m diameter)
S = np.pi * R ** 2                         # m^2, reference area
L_TOT = 70.0                               # m, gimbal plane to nose tip
# mass model: (s0, s1, kg), uniform over s0..s1 m forward of the gimbal plane
DRY = [(0, 4, 4000.0), (4, 17, 4500.0), (17, 19, 1300.0), (19, 43, 8000.0), (43, 48, 3000.0),   # stage-1 structure
       (48, 51, 800.0), (51, 56.5, 1500.0), (56.5, 57.5, 700.0), (48.0, 49.0, 500.0),          # stage 2, its engine
       (59, 64, 15000.0), (57.5, 70, 2000.0)]                                                  # payload, fairing
ENGINE = 4200.0                            # kg, 9 stage-1 engines at the gimbal (rigid body only)
S2_PROP = [(48, 51, 25000.0), (51, 56.5, 65000.0)]   # stage-2 RP-1, LOX: full during stage-1 flight
RP0, LOX0 = 111000.0, 289000.0             # kg, stage-1 RP-1 and LOX
RP_TANK, LOX_TANK = (4.0, 17.0), (19.0, 43.0)
T_SL, T_VAC, ISP_VAC = 7.6e6, 8.2e6, 311.0
MDOT = T_VAC / (ISP_VAC * G0)              # kg/s at full thrust
PROP_USABLE = 0.97 * (RP0 + LOX0)
A_MAX = 45.0                               # m/s^2, axial acceleration limit (throttle)
WALL = [(0, 4, 73e9, 0.006), (4, 43, 73e9, 0.005), (43, 48, 73e9, 0.006), (48, 57.5, 73e9, 0.004),
        (57.5, 70, 60e9, 0.003)]           # (s0, s1, E Pa, smeared wall m)
XI = 1.841                                 # first root of J1'
TIMES = [4.0, 10.0, 20.0, 30.0, 40.0, 48.5, 56.0, 64.0, 72.0, 80.0, 90.0, 100.0, 110.0, 120.0, 130.0, 140.0, 152.0]
OMEGA_N, ZETA, AERO_FLOOR = 0.6, 0.7, 2.5  # gain rule (header item 7)
S_IMU, S_CP, NMODES = 57.0, 60.0, 4
M0 = RP0 + LOX0 + sum(d[2] for d in DRY) + ENGINE + sum(p[2] for p in S2_PROP)


def atmosphere(h):
    if h < 11000:
        T = 288.15 - 0.0065 * h
        p = 101325 * (T / 288.15) ** 5.2559
    else:
        T = 216.65
        p = 22632 * np.exp(-(h - 11000) / 6341.6)
    return p / (287.05 * T), p, np.sqrt(1.4 * 287.05 * T)


def cd(M):
    return float(np.interp(M, [0, 0.8, 1.05, 1.5, 3.0, 5.0], [0.30, 0.30, 0.50, 0.45, 0.30, 0.25]))


def cna(M):
    return float(np.interp(M, [0, 0.8, 1.2, 3.0, 5.0], [2.0, 2.0, 2.4, 2.0, 2.0]))


def throttle(t):
    return float(np.interp(t, [0, 45, 50, 70, 75], [1, 1, 0.7, 0.7, 1]))


def ascent(dt=0.01):
    """Rows (t, h, v, gamma, m, T, q, Mach, D, (T - D)/m) every ``dt`` until the usable propellant is gone."""
    h, v, gam, t, m = 0.0, 0.0, np.radians(90.0), 0.0, M0
    out = []
    kicked = False
    while M0 - m < PROP_USABLE:
        rho, p, a = atmosphere(h)
        T = (T_VAC - (T_VAC - T_SL) * p / 101325) * throttle(t)
        Dq = 0.5 * rho * v * v * S * cd(v / a)
        if (T - Dq) / m > A_MAX:
            T = A_MAX * m + Dq
        M = v / a
        q = 0.5 * rho * v * v
        Dr = q * S * cd(M)
        out.append((t, h, v, gam, m, T, q, M, Dr, (T - Dr) / m))
        acc = (T - Dr) / m - G0 * np.sin(gam)
        if t >= 8.0 and not kicked:
            gam = np.radians(89.5)
            kicked = True
        dgam = -(G0 * np.cos(gam)) / v if kicked else 0.0
        v += acc * dt
        gam += dgam * dt
        h += v * np.sin(gam) * dt
        m -= T / (T_VAC - (T_VAC - T_SL) * p / 101325) * MDOT * dt
        t += dt
    return np.array(out)


def props(used):
    """Mass items (s0, s1, kg) without the slosh masses, and the two stage-1 tanks' slosh analogs."""
    frac = 1.0 - used / (RP0 + LOX0)
    items = list(DRY) + list(S2_PROP)
    tanks = []
    for (s0, s1), m0 in ((RP_TANK, RP0), (LOX_TANK, LOX0)):
        mliq = m0 * frac
        h = (s1 - s0) * frac
        m1 = mliq * 0.4547 * (R / h) * np.tanh(XI * h / R)
        Lp = R / (XI * np.tanh(XI * h / R))
        surf = s0 + h
        tanks.append(dict(m1=m1, L=Lp, hinge_s=surf, mass_s=surf - Lp))
        items.append((s0, s0 + h, mliq - m1))
    return items, tanks


def rigid(used):
    items, tanks = props(used)
    ms = [(0.5 * (a + b), m) for a, b, m in items] + [(0.0, ENGINE)] + [(k["mass_s"], k["m1"]) for k in tanks]
    mt = sum(m for _, m in ms)
    cg = sum(s * m for s, m in ms) / mt
    red = [(0.5 * (a + b), m, b - a) for a, b, m in items] + [(0.0, ENGINE, 0.0)]
    mr = sum(m for _, m, _ in red)
    inertia = sum(m * ((s - cg) ** 2 + ln * ln / 12 + R * R / 4) for s, m, ln in red)
    return mt, mr, cg, inertia, tanks


def beam_modes(used, n_modes=NMODES, ds=0.5):
    """Free-free modes: (Hz, modal mass for deflection 1 at the gimbal, nodes, deflection, slope)."""
    items, _ = props(used)
    nodes = np.arange(0.0, L_TOT + 1e-9, ds)
    ndof = 2 * nodes.size
    K = np.zeros((ndof, ndof))
    Mm = np.zeros((ndof, ndof))
    for e in range(nodes.size - 1):
        s0, s1 = nodes[e], nodes[e + 1]
        mid, ln = 0.5 * (s0 + s1), s1 - s0
        E, tw = next((w[2], w[3]) for w in WALL if w[0] <= mid < w[1])
        EI = E * np.pi * R ** 3 * tw
        mu = sum(m / (b - a) for a, b, m in items if a <= mid < b)
        k = EI / ln ** 3 * np.array([[12, 6 * ln, -12, 6 * ln], [6 * ln, 4 * ln * ln, -6 * ln, 2 * ln * ln],
                                     [-12, -6 * ln, 12, -6 * ln], [6 * ln, 2 * ln * ln, -6 * ln, 4 * ln * ln]])
        m = mu * ln / 420 * np.array([[156, 22 * ln, 54, -13 * ln], [22 * ln, 4 * ln * ln, 13 * ln, -3 * ln * ln],
                                      [54, 13 * ln, 156, -22 * ln], [-13 * ln, -3 * ln * ln, -22 * ln, 4 * ln * ln]])
        idx = slice(2 * e, 2 * e + 4)
        K[idx, idx] += k
        Mm[idx, idx] += m
    w2, V = scipy.linalg.eigh(K, Mm)
    out = []
    for j in range(2, 2 + n_modes):                  # the first two are the rigid-body modes
        phi = V[:, j] / V[0, j]
        out.append(dict(f_hz=float(np.sqrt(w2[j]) / (2 * np.pi)), gm=float(phi @ Mm @ phi), nodes=nodes,
                        w=phi[0::2], slope=phi[1::2]))
    return out


def _series(tr):
    def row(t):
        return tr[int(round(t / 0.01))]
    # the mid-body gyro: where mode 1's slope crosses zero on the stage-1 barrel at max-q
    md = beam_modes(M0 - row(48.5)[4])[0]
    nodes, sl = md["nodes"], md["slope"]
    k = next(k for k in range(len(nodes) - 1) if sl[k] * sl[k + 1] <= 0 and 15 < nodes[k] < 50)
    s_mid = round(2 * (nodes[k] - sl[k] * (nodes[k + 1] - nodes[k]) / (sl[k + 1] - sl[k]))) / 2
    ser = {k: [] for k in ("mr", "I", "a", "v", "T", "N", "xcp", "xg", "Kp", "Kd", "cg")}
    slo = [dict(m=[], L=[], hx=[]) for _ in range(2)]
    ben = [dict(f=[], gm=[], sg=[], imu=[], mid=[]) for _ in range(NMODES)]
    for t in TIMES:
        r = row(t)
        used = M0 - r[4]
        _, mr, cg, inertia, tanks = rigid(used)
        T, M, a_ax, v = r[5], r[7], r[9], r[2]
        N = r[6] * S * cna(M)
        mu_c, mu_a = T * cg / inertia, N * (S_CP - cg) / inertia
        kp = max((OMEGA_N ** 2 + mu_a) / mu_c, AERO_FLOOR * mu_a / mu_c)
        for key, val in zip(ser, (mr, inertia, a_ax, v, T, N, S_CP - cg, -cg, kp, 2 * ZETA * OMEGA_N / mu_c, cg),
                            strict=True):
            ser[key].append(val)
        for j, tk in enumerate(tanks):
            slo[j]["m"].append(tk["m1"])
            slo[j]["L"].append(tk["L"])
            slo[j]["hx"].append(tk["hinge_s"] - cg)
        for j, md in enumerate(beam_modes(used)):
            ben[j]["f"].append(md["f_hz"])
            ben[j]["gm"].append(md["gm"])
            ben[j]["sg"].append(md["slope"][0])
            ben[j]["imu"].append(np.interp(S_IMU, md["nodes"], md["slope"]))
            ben[j]["mid"].append(np.interp(s_mid, md["nodes"], md["slope"]))
    return ser, slo, ben, s_mid


def _f(v, n=4):
    return "[" + ", ".join(f"{x:.{n}g}" for x in v) + "]"


def vehicle_toml() -> str:
    """The vehicle file's text."""
    s, slo, ben, s_mid = _series(ascent())
    out = [HEADER]
    w = out.append
    w("[trajectory]")
    w(f"flight_time_s = {_f(TIMES, 5)}")
    w('interpolation = "pchip"\n')
    w("[trajectory.events]")
    w("liftoff = 10.0                            # tower clear, 48 m/s")
    w("max_q = 48.5                              # the ascent's peak dynamic pressure, 30.7 kPa (Mach 1.02)")
    w("meco = 152.0                              # first-stage engine cutoff (usable propellant gone at 153.2 s)\n")
    w("[trajectory.autopilot]                    # [DER] gain rule of the header "
      "(rigid-body w_n 0.6 rad/s, zeta 0.7, aero floor)")
    w(f"Kp = {_f(s['Kp'])}")
    w(f"Kd_s = {_f(s['Kd'])}")
    w('attitude_sensor = "IMU"')
    w("rate_weights = { IMU = 0.2, midbody = 0.8 }   # [EST] mostly the mid-body gyro at the mode-1 antinode (header)")
    w('attitude_filter = "../filters/medium_two_stage_attitude_filter.json"   # [EST] header item 8\n')
    w("[trajectory.rigid_body]                   # [DER] mass model and ascent of the header")
    for key, name in (("mr", "mass_reduced_kg"), ("I", "pitch_inertia_reduced_kg_m2"), ("a", "axial_accel_m_s2"),
                      ("v", "velocity_m_s"), ("T", "thrust_gimballed_N"), ("T", "thrust_total_N"),
                      ("N", "normal_force_slope_N_per_rad"), ("xcp", "x_cp_m")):
        w(f"{name} = {_f(s[key])}")
    w(f"x_gimbal_m = {_f(s['xg'])}\n")
    for j, name in enumerate(("RP1", "LOX")):
        w("[[trajectory.slosh]]                      # [DER] first mode, Abramson's cylindrical-tank analog (header)")
        w(f'name = "{name}"')
        w('model = "pendulum"')
        w(f"mass_kg = {_f(slo[j]['m'])}")
        w(f"pendulum_length_m = {_f(slo[j]['L'])}")
        w(f"hinge_x_m = {_f(slo[j]['hx'])}")
        w("damping_ratio = 0.01                      # [EST] ring-baffled tank\n")
    for j, b in enumerate(ben):
        w("[[trajectory.bending]]                    # [DER] free-free beam of the header, deflection 1 at the gimbal")
        w(f'name = "bending_{j + 1}"')
        w(f"frequency_hz = {_f(b['f'])}")
        w("damping_ratio = 0.005                     # [SEED] <= 0.5 %")
        w(f"generalized_mass_kg = {_f(b['gm'])}")
        w("deflection_gimbal = 1.0")
        w(f"slope_gimbal_rad_per_m = {_f(b['sg'])}")
        w(f"slope_at_sensor_rad_per_m = {{ IMU = {_f(b['imu'])}, midbody = {_f(b['mid'])} }}\n")
    w("[[trajectory.sensor]]")
    w('name = "IMU"                              # stage-2 avionics bay, 57 m above the gimbal plane')
    w(f"x_m = {_f([S_IMU - c for c in s['cg']])}")
    w('kind = ["rate_gyro", "attitude"]\n')
    w("[[trajectory.sensor]]")
    w(f'name = "midbody"                          # stage-1 intertank-LOX barrel, {s_mid:g} m above the '
      'gimbal plane (header)')
    w(f"x_m = {_f([s_mid - c for c in s['cg']])}")
    w('kind = ["rate_gyro"]')
    return "\n".join(out) + "\n"


def requirements_toml(vehicle_path=VEHICLE) -> str:
    """The base requirement set's text, from the vehicle file (its header: the rule)."""
    from workbench.launch_vehicle.flight_design import _phase_window
    from workbench.launch_vehicle.flight_requirements import _base_autopilot, _eq9
    from workbench.launch_vehicle.margins import Criteria
    from workbench.launch_vehicle.rate_path import rate_path_loop
    from workbench.launch_vehicle.vehicle import read_vehicle

    v = read_vehicle(vehicle_path)
    rows = []
    for t in v.trajectory.times_s:
        ft = v.at(float(t))
        rp = rate_path_loop(ft, _base_autopilot(ft), Criteria.from_mapping(ft.criteria, "<vehicle>", "criteria"))
        bm = rp.margins(None, [1.0])
        if bm.mode_peak_gain_db[0, bm.modes.names.index("bending_1")] < 0:
            continue                                 # gain-stabilized unfiltered: no phase row
        fb, target = _eq9(ft, "bending_1", -360.0)
        lo, hi = _phase_window(rp, "bending_1", target, 45.0)
        rows.append((fb, lo, hi, float(t)))
    rows.sort()
    groups: list[list] = []
    for r in rows:
        if groups and r[0] <= groups[-1][0][0] * 1.02:
            groups[-1].append(r)
        else:
            groups.append([r])
    out = [REQUIREMENTS_HEADER]
    for g in groups:
        ts = ", ".join(f"{r[3]:g}" for r in g)
        out.append(f"[[phase]]\nfrequency_hz = {np.mean([r[0] for r in g]):.4f}\nmin_deg = {max(r[1] for r in g):.1f}\n"
                   f"max_deg = {min(r[2] for r in g):.1f}\nrationale = \"bending_1 phase stabilization at {ts} s: "
                   "margin >= 45 deg\"\n")
    out.append(REQUIREMENTS_GAIN)
    return "\n".join(out)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    check = "--check" in argv
    text = vehicle_toml()
    if check:
        same = VEHICLE.read_text(encoding="utf-8") == text
        same_req = REQUIREMENTS.read_text(encoding="utf-8") == requirements_toml()
        print(f"{VEHICLE.name}: {'same' if same else 'DIFFERS'}; "
              f"{REQUIREMENTS.name}: {'same' if same_req else 'DIFFERS'}")
        return 0 if same and same_req else 1
    VEHICLE.write_text(text, encoding="utf-8")
    REQUIREMENTS.write_text(requirements_toml(), encoding="utf-8")
    return 0


HEADER = """\
# Medium two-stage kerosene/LOX launcher, first-stage flight (liftoff to first-stage cutoff) -- ESTIMATES
# ---------------------------------------------------------------------------
# A second vehicle for the launch-vehicle study (issue 19), NOT a real vehicle: a 70 m x 3.7 m
# two-stage launcher of the Atlas V / Falcon 9 size class, 536 t at ignition.  Nothing here is
# tuned to the seed-000 booster or to the study: the stated estimates [EST] below go through
# stated models, and every series in [trajectory] is their output [DER], rounded to 4 digits.
# Format: docs/formats/vehicle-trajectory.md; keys docs/launch_vehicle.md; signs
# docs/launch_vehicle_model.md 1.1 (x forward of the c.g. at that time, slopes dphi/dx with x
# forward, deflection 1 at the gimbal).  Section docs/launch_vehicle_second.md.
# Generated by models/vehicles/medium_two_stage_derivation.py (the models below, as code); edit that.
#
# 1. Mass model [EST]; stations s forward of the gimbal plane (s = 0), nose tip at s = 70 m.
#    Stage 1: engine section 0-4 m (4.0 t), RP-1 tank 4-17 m (4.5 t, 111 t RP-1), intertank
#    17-19 m (1.3 t), LOX tank 19-43 m (8.0 t, 289 t LOX; O/F 2.6), interstage 43-48 m (3.0 t);
#    9 engines lumped at the gimbal (4.2 t, rigid body and tail-wags-dog only).  Stage 2 (full
#    during stage-1 flight): RP-1 48-51 m (25 t), LOX 51-56.5 m (65 t), 2.8 t structure, 0.5 t
#    engine, avionics bay 56.5-57.5 m; payload 15 t over 59-64 m; fairing 2 t over 57.5-70 m.
#    Each item is uniform over its span; a tank's liquid fills from its aft end and both stage-1
#    tanks drain together at the mixture ratio.
# 2. Propulsion and ascent [EST -> DER]: thrust 7.6 MN sea level, 8.2 MN vacuum (linear in
#    ambient pressure), Isp 311 s vacuum (mass flow 2689 kg/s at full thrust), 97 % of the
#    stage-1 propellant usable; throttle 70 % from 50 to 70 s (ramps 45-50, 70-75 s) through
#    max-q, axial acceleration held at 45 m/s^2 (4.6 g) near the end.  Point-mass ascent
#    (1976 US standard troposphere, isothermal above 11 km; drag C_D 0.30 subsonic, 0.50 at
#    Mach 1.05, 0.45 at 1.5, 0.30 at 3, 0.25 at 5; reference area pi 1.85^2 m^2), vertical for 8 s,
#    then a gravity turn from a 0.5 deg pitch-over: max-q 30.7 kPa at 48.5 s (Mach 1.02, 6.8 km),
#    cutoff at 153 s (88 km, 2.6 km/s).  The trajectory rows give axial acceleration (T - D)/m,
#    velocity, thrust (all nine engines gimbal: gimballed = total).
# 3. Rigid body [DER]: mass without the two stage-1 slosh masses; pitch inertia of that mass
#    about the total c.g. (each item as a uniform rod plus m R^2 / 4).  Normal-force slope
#    q S C_N_alpha with C_N_alpha 2.0 /rad subsonic, 2.4 at Mach 1.2, 2.0 from Mach 3 [EST:
#    slender-body nose lift]; centre of pressure 10 m aft of the nose tip (s = 60 m) [EST]:
#    29 m forward of the c.g. at max-q, aerodynamically unstable (the seed booster: 17 m of 100 m).
# 4. Slosh [DER]: the first lateral mode of each stage-1 tank, flat-bottomed cylinder of radius
#    R = 1.85 m and liquid depth h (H. N. Abramson, NASA SP-106, 1966, ch. 6; F. T. Dodge, "The
#    new dynamic behavior of liquids in moving containers", SwRI 2000): slosh mass
#    m_1 = m_liquid 0.4547 (R/h) tanh(1.841 h/R), pendulum length R / (1.841 tanh(1.841 h/R)),
#    so w = sqrt(a/L) is the SP-106 frequency; hinge at the free surface [EST]; 1 % damping
#    [EST: ring baffles].  Stage-2 tanks are full to the dome (no free surface) [EST].
#    Frequencies 0.59-1.06 Hz: on top of the first bending mode (the seed booster: 0.42-0.56).
# 5. Bending [DER]: free-free Euler-Bernoulli beam, 140 cubic (Hermite) elements of 0.5 m,
#    consistent mass; mass per length from item 1 less the slosh masses and the stage-1 engines
#    (as CR-826 Appendix A's modes); EI = E pi R^3 t with E 73 GPa (aluminium-lithium) and a
#    smeared wall t of 6 mm (engine section, interstage), 5 mm (stage-1 tanks), 4 mm (stage 2),
#    fairing 3 mm at E 60 GPa (composite) [EST: orthogrid barrels; hoop stress of 3.5 bar tanks
#    needs 2.6 mm of skin].  The first four modes (0.95-2.2, 2.7-5.0, 4.9-11.2, 7.5-17.9 Hz along
#    the flight), modal slopes at the gimbal and the sensors from the element rotations, modal
#    mass for deflection 1 at the gimbal; damping 0.5 % [SEED].
# 6. Sensors [EST]: an IMU (attitude and rate) in the stage-2 avionics bay (s = 57 m) and a
#    rate gyro on the stage-1 barrel at s = 32 m, where mode 1's slope is zero at max-q (its
#    mid-body antinode: a gyro at zero slope does not see the mode), blended
#    0.2 IMU / 0.8 mid-body (cf. the seed booster's 0.1 forward / 0.8 intertank / 0.1 aft).
# 7. Autopilot gains [DER]: seed 000 Eq. 7 PD on the rigid body theta'' = mu_a theta + mu_c delta
#    (mu_c = T_c l_c / I, mu_a = L_alpha l_alpha / I) placed at w_n = 0.6 rad/s, zeta = 0.7
#    [EST; the seed booster's rigid loop at its three named times: 0.52-0.65 rad/s, 0.62-0.78]:
#    Kp = (w_n^2 + mu_a) / mu_c, Kd = 2 zeta w_n / mu_c, with Kp at least 2.5 mu_a / mu_c (8 dB
#    aero gain margin before any filter lag: the 6 dB criterion and 2 dB for the filter).
# 8. Attitude-path filter [EST]: a 2nd-order Butterworth low-pass at 2.0 Hz (Tustin, prewarped,
#    50 Hz; -0.4 dB and -48 deg at 1.1 Hz, -6.9 dB at 2.8 Hz, -4.8 deg at the 0.12 Hz crossover).
#    Without it the forward IMU feeds bending_2 (2.7-3.4 Hz, slope -0.1 to -0.3 rad/m there)
#    through the attitude path alone at -2.7 to -4.1 dB from 4 to 56 s, above the -6 dB a gain
#    stabilization needs, so that no rate filter could gain-stabilize it (the seed booster has a
#    2 Hz attitude notch for the same reason).  docs/launch_vehicle_second.md shows the numbers.
# Actuator, gyros, 50 Hz digital loop and criteria: the tables below.
# ---------------------------------------------------------------------------

[meta]
name = "Medium two-stage launcher (estimated), liftoff to first-stage cutoff"
source = "engineering estimates through a mass, ascent, slosh and beam model (file header); not a real vehicle"
default_time = "max_q"

[engine]                                   # 9 engines lumped at the gimbal [EST]
mass_kg = 4200.0
cg_aft_of_gimbal_m = 0.8
inertia_about_gimbal_kg_m2 = 3900.0        # 4200 (0.8^2 + 0.3) [DER]

[actuator]
model = "second_order"                     # hydraulic TVC, ~5 Hz [EST] (the seed booster: 4 Hz)
omega_rad_s = 30.0
damping_ratio = 0.6

[sensor_dynamics]
rate_gyro_omega_rad_s = 150.0              # ~24 Hz 2nd-order rate gyros [EST]
rate_gyro_damping_ratio = 0.7
attitude_lag_s = 0.0

[digital]
sample_time_s = 0.02                       # 50 Hz autopilot [SEED]
compute_delay_s = 0.01                     # [EST]
sensor_delay_s = 0.005                     # [EST]

[criteria]                                 # seed 000 section 3 / docs/launch_vehicle_model.md 3
aero_gain_margin_db = 6.0
rigid_gain_margin_db = 6.0
rigid_phase_margin_deg = 30.0
bending_gain_margin_db = 6.0
bending_phase_margin_deg = 30.0
slosh_gain_margin_db = 6.0
slosh_phase_margin_deg = 30.0

# =============================================================================
"""

REQUIREMENTS_HEADER = """\
# Rate-gyro bending-filter requirements of the medium two-stage launcher (estimated) -- the
# base set of its whole-flight study (models/studies/launch_vehicle_medium_two_stage.toml), in
# the role seed 000's Table 1 plays for the seed booster.  Derived from the vehicle
# (models/vehicles/medium_two_stage_trajectory.toml), not tuned to a design:
# * gain rows: a passband of +-1 dB from 0.03 to 0.3 Hz (the aero crossings and the rigid-body
#   crossovers, 0.11-0.13 Hz, along the flight) and no gain above +1 dB from 0.3 to 2.5 Hz
#   (the slosh modes, 0.5-1.2 Hz, are gain-stabilized unfiltered at -0.1 to -10 dB, and bending_1),
#   the structure of seed 000 Table 1's first two gain rows;
# * phase rows (hard): at every tabulated time where bending_1 is phase-stabilized unfiltered
#   (4 to 140 s; at 152 s it peaks at -8.1 dB), at its coupled frequency, the window of constant
#   rate-filter phases around the seed 000 Eq. 9 target (phi_b = -360 deg) that keeps its phase
#   margin at least 45 deg (the 30 deg criterion + 15) in the rate-path model L = A + R H
#   (workbench.launch_vehicle.flight_design._phase_window, the rule of flight_rows(eq9_windows=True));
#   times within 2 % in frequency merged (intersection).  Generated by
#   models/vehicles/medium_two_stage_derivation.py; docs/launch_vehicle_second.md.
# The stop-band rows (gain stabilization of bending_2..4 at every analysed time) and the rigid-body
# budgets are derived by the study itself (docs/launch_vehicle_flight.md).

[meta]
name = "Rate-gyro bending filter, medium two-stage launcher (derived)"
domain = "z"
sample_time_s = 0.02
order = 8
"""

REQUIREMENTS_GAIN = """\
[[gain]]
band_hz = [0.03, 0.30]
min_db = -1.0
max_db = 1.0
rationale = "Passband ripple: aero crossings and rigid-body crossovers"

[[gain]]
band_hz = [0.30, 2.50]
max_db = 1.0
rationale = "Transition band peak: slosh and bending_1"
"""


if __name__ == "__main__":
    sys.exit(main())
