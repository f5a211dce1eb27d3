#!/usr/bin/env python3
"""What a simulated stop's data can tell, measured on the truth (docs/BENCHMARKS.md, "What a
stop's neighbours can tell ..." and "Where a standing scanner's along-street information lies").

  stop_analysis.py prior SIM RUN        the ideal prior: a cubic through the true drift's value
                                        and rate at the stop's joins, against our fit
  stop_analysis.py information SIM RUN  along-street information per second of the stop
                                        fragment, kept by the planar voxels or not, and its
                                        pull at the truth

SIM: a `sscreg simulate` output (truth.json, truth.las, reference.las, truth_trajectory.csv);
RUN: its `sscreg register` output (report.json) with `sscreg evaluate --truth SIM --out RUN >
RUN.eval.json` beside it (prior only). Needs python3-numpy and python3-scipy (Debian).
"""
import json
import math
import struct
import sys

import numpy as np


def read_las(path, classes=False):
    """Positions (m, float64) and GPS times of a LAS 1.2-1.4 file, point formats 0-10 (and, with
    `classes`, the ASPRS classification)."""
    with open(path, "rb") as f:
        h = f.read(375)
        if h[:4] != b"LASF":
            sys.exit(f"{path}: not a LAS file (no LASF signature at offset 0)")
        offset = struct.unpack_from("<I", h, 96)[0]
        fmt = h[104] & 0x3F
        rec = struct.unpack_from("<H", h, 105)[0]
        n = struct.unpack_from("<I", h, 107)[0]
        if n == 0 and (h[24], h[25]) >= (1, 4):
            n = struct.unpack_from("<Q", h, 247)[0]
        scale = np.array(struct.unpack_from("<3d", h, 131))
        origin = np.array(struct.unpack_from("<3d", h, 155))
        if fmt in (0, 2):
            sys.exit(f"{path}: point format {fmt} has no GPS time")
        f.seek(offset)
        raw = np.frombuffer(f.read(n * rec), dtype=np.uint8).reshape(n, rec)
    xyz = raw[:, :12].copy().view("<i4").reshape(n, 3).astype(np.float64) * scale + origin
    t_at = 22 if fmt >= 6 else 20
    t = raw[:, t_at:t_at + 8].copy().view("<f8").reshape(n)
    if classes:
        return xyz, t, (raw[:, 16] if fmt >= 6 else raw[:, 15] & 31).astype(int)
    return xyz, t


def stop_fragment(run):
    report = json.load(open(f"{run}/report.json"))
    for f in report["fragments"]:
        if f["ssc"].get("holds_stop"):
            return report, f
    sys.exit(f"{run}/report.json: no fragment holds a stop")


def along_street(fragment):
    u = np.array(fragment["fine"]["poles"]["direction"][:2] + [0.0])
    return u / np.linalg.norm(u)


def drift_at(m, t):
    """truth.json's drift (tx, ty, tz, rx, ry, rz) at time t (core/sim/drift.cpp)."""
    def raw(k, tau):
        tau = max(0.0, tau)
        env = 1 - math.exp(-tau / m["grow_s"])
        return m["amp"][k] * env * (m["w_sin1"][k] * math.sin(2 * math.pi * tau / m["period1"][k] + m["phase1"][k]) +
                                    m["w_sin2"][k] * math.sin(2 * math.pi * tau / m["period2"][k] + m["phase2"][k]) +
                                    m["w_lin"][k] * tau / m["duration"])
    tau, tau_reset = t - m["t_start"], m["t_reset"] - m["t_start"]
    v = np.zeros(6)
    for k in range(6):
        x = raw(k, tau)
        if tau > tau_reset:
            s = min(1.0, (tau - tau_reset) / m["reset_blend_s"])
            x -= m["reset_ratio"] * raw(k, tau_reset) * s * s * (3 - 2 * s)
        v[k] = x + (m["offset"][k] if k < 3 else 0.0)
    return v


def prior(sim, run):
    m = json.load(open(f"{sim}/truth.json"))["drift"]
    report, f = stop_fragment(run)
    ev = json.load(open(f"{run}.eval.json"))["fragments"][f["index"]]
    a, b = f["gps_time"]

    def error(t, lever):  # a point's horizontal error at `lever` from the scanner
        d = drift_at(m, t)
        return d[:3] + np.cross(d[3:], lever)

    misses, lines = [], []
    for lever in (np.array([0.0, 8.0, 2.0]), np.array([0.0, -8.0, 2.0])):
        ts = np.linspace(a, b, 400)
        mean = np.array([error(t, lever) for t in ts]).mean(0)
        h = 0.05
        pa, pb = error(a, lever), error(b, lever)
        da, db = (pa - error(a - h, lever)) / h, (error(b + h, lever) - pb) / h
        cubic = (pa + pb) / 2 + (b - a) * (da - db) / 12  # the mean of the Hermite cubic over [a, b]
        line = (pa + pb) / 2
        misses.append(1e3 * np.linalg.norm((cubic - mean)[:2]))
        lines.append(1e3 * np.linalg.norm((line - mean)[:2]))
    shift = 1e3 * math.hypot(*ev["excess_shift_m"][:2])
    print(f"stop [{a:.1f}, {b:.1f}) s: ours {1e3 * ev['excess_m']:.2f} mm above the floor, shifted {shift:.1f} mm from the floor's "
          f"transform; the ideal cubic through the joins misses the mean error by {np.mean(misses):.1f} mm, a line by {np.mean(lines):.1f} mm "
          f"(points 8 m to either side, 2 m up)")


def information(sim, run):
    from scipy.spatial import cKDTree

    _, f = stop_fragment(run)
    a, b = f["gps_time"][0] - 2, f["gps_time"][1] + 2
    u = along_street(f)
    w = np.array([-u[1], u[0], 0.0])
    truth, t, cls = read_las(f"{sim}/truth.las", classes=True)
    keep = (t >= a) & (t < b)
    P, T, C = truth[keep][::5], t[keep][::5], cls[keep][::5]  # every 5th point
    ref, _ = read_las(f"{sim}/reference.las")
    lo, hi = P.min(0) - 2, P.max(0) + 2
    R = ref[np.all((ref >= lo) & (ref <= hi), axis=1)]
    origin = R.mean(0)
    R, P = R - origin, P - origin
    tree = cKDTree(R)
    _, nn = tree.query(R, k=20)
    c = R[nn] - R[nn].mean(1, keepdims=True)
    _, vec = np.linalg.eigh(np.einsum("nki,nkj->nij", c, c) / 20)
    N = vec[:, :, 0]  # the reference's normals (k = 20 PCA)
    # Planar voxels, emulated on the reference: 1 m, >= 100 points, C >= 0.7 within 10 degrees.
    key = np.floor(R).astype(np.int64)
    key = (key[:, 0] * 73856093) ^ (key[:, 1] * 19349663) ^ (key[:, 2] * 83492791)
    _, vox, count = np.unique(key, return_inverse=True, return_counts=True)
    vox = vox.ravel()
    planar = np.zeros(len(count), bool)
    order, start = np.argsort(vox), np.r_[0, np.cumsum(count)]
    for v in np.nonzero(count >= 100)[0]:
        nv = N[order[start[v]:start[v + 1]]].copy()
        nv[nv @ nv[0] < 0] *= -1
        mean = nv.mean(0) / np.linalg.norm(nv.mean(0))
        planar[v] = (np.abs(nv @ mean) >= math.cos(math.radians(10))).mean() >= 0.7
    dist, j = tree.query(P, k=1, distance_upper_bound=1.0)
    matched = np.isfinite(dist)
    n = np.zeros_like(P)
    n[matched] = N[j[matched]]
    in_planar = np.zeros(len(P), bool)
    in_planar[matched] = planar[vox[j[matched]]]
    r = np.zeros(len(P))
    r[matched] = np.einsum("ij,ij->i", n[matched], P[matched] - R[j[matched]])

    def info(sel):
        return ((n[sel] @ u) ** 2).sum()

    def pull(sel):  # where least squares on these points alone moves them along the street (mm)
        g = n[sel] @ u
        return 1e3 * (r[sel] * g).sum() / max((g * g).sum(), 1e-12)

    near = matched & (dist < 0.1)
    second = np.floor(T - f["gps_time"][0]).astype(int)
    print(f"stop [{f['gps_time'][0]:.1f}, {f['gps_time'][1]:.1f}) s, along the street ({u[0]:.3f}, {u[1]:.3f}); every 5th point "
          f"matched within 0.1 m of the reference. Per second: information along / across / up, the planar voxels' share of "
          f"the along-street information, the pull at the truth of all points and of the planar voxels' (mm)")
    for q in range(second.min(), second.max() + 1):
        s = near & (second == q)
        print(f"  {f['gps_time'][0] + q:14.2f}  {info(s):8.1f} {((n[s] @ w) ** 2).sum():8.1f} {(n[s][:, 2] ** 2).sum():8.1f}"
              f"  planar {info(s & in_planar) / max(info(s), 1e-12):5.2f}  pull {pull(s):7.1f} / {pull(s & in_planar):7.1f}")
    if len(sys.argv) > 5:
        s0, s1 = float(sys.argv[4]), float(sys.argv[5])
        standing = (T >= s0) & (T < s1)
        print(f"pooled over [{s0}, {s1}) s: points, along-street information, pull at the truth (mm)")
        for name, sel in [("planar voxels, within 5 cm", standing & matched & in_planar & (dist < 0.05)),
                          ("outside them, within 5 cm", standing & matched & ~in_planar & (dist < 0.05)),
                          ("all within 0.1 m", standing & near)]:
            print(f"  {name:28s} {sel.sum():8d} {info(sel):9.1f} {pull(sel):7.1f}")
        # By what the points are (the truth's ASPRS classes): what the static filter keeps or drops.
        print("  within 0.1 m, by the truth's class:")
        names = {2: "ground", 3: "low vegetation", 4: "medium vegetation", 5: "high vegetation", 6: "building", 11: "road"}
        for k in np.unique(C[standing & near]):
            sel = standing & near & (C == k)
            print(f"    {names.get(k, f'class {k}'):26s} {sel.sum():8d} {info(sel):9.1f} {pull(sel):7.1f}"
                  f"  (planar voxels {info(sel & in_planar):7.1f})")


if __name__ == "__main__":
    if len(sys.argv) < 4 or sys.argv[1] not in ("prior", "information"):
        sys.exit(__doc__ + "\n  information takes an optional standing span: ... information SIM RUN FROM TO (GPS s)")
    (prior if sys.argv[1] == "prior" else information)(sys.argv[2], sys.argv[3])
