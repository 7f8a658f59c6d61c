#!/usr/bin/env python3
"""The fitter's pipeline in scipy, for the speed comparison in BENCHMARKS.md (not run in CI).

Same work as `gncvt fit --model auto` (src/fit): group the bench CSV by (r_G, F_sec to 100 N,
w_pri to 5 rad/s); per operating point the Eq. 9 line, mu_eff by Eq. 12 with R_sec from the
belt geometry, the micro-slip start regression, the joint (r_w0, model) fits of tanh, exp and
magic with scipy.optimize.curve_fit (MINPACK lmder, analytic Jacobians), AICc choice, the
efficiency optimum; then the mu_eff and T_loss tables. Timed over repeated runs; with
`--compare FIT.json` (a `gncvt fit --format json` document of the same CSV) it checks that the
chosen models and residuals match.

    cargo run --release -- bench-data > /tmp/bench.csv
    cargo run --release -- fit --input /tmp/bench.csv --format json > /tmp/fit.json
    python3 benches/scipy_fit.py /tmp/bench.csv --compare /tmp/fit.json
"""

import argparse
import csv
import json
import math
import time

import numpy as np
from scipy.optimize import curve_fit, minimize_scalar

CENTER_DISTANCE_M = 0.155
BELT_LENGTH_M = 0.661
COS_BETA = math.cos(math.radians(11.0))
COLUMNS = ["ratio_geometric", "omega_pri_rad_s", "omega_sec_rad_s", "torque_pri_nm", "torque_sec_nm", "force_sec_n"]


def radius_sec(r):
    """Secondary running radius from the fixed belt length (MODEL.md §4), Newton."""
    a, length = CENTER_DISTANCE_M, BELT_LENGTH_M
    rs = (length - 2 * a) / (math.pi * (1 + r))
    for _ in range(50):
        d = (r - 1) * rs
        f = math.pi * (r * rs + rs) + 2 * d * math.asin(d / a) + 2 * math.sqrt(a * a - d * d) - length
        df = math.pi * (r + 1) + 2 * (r - 1) * math.asin(d / a)
        step = f / df
        rs -= step
        if abs(step) < 1e-15 * rs:
            break
    return rs


def tanh(s, mu_max, s0):
    return mu_max * np.tanh(s / s0)


def tanh_jac(s, mu_max, s0):
    t = np.tanh(s / s0)
    sech2 = 1 - t * t
    return t, -mu_max * sech2 * s / s0**2, mu_max * sech2 / s0


def exp(s, mu_max, s0):
    return mu_max * (1 - np.exp(-np.abs(s) / s0)) * np.sign(s)


def exp_jac(s, mu_max, s0):
    e = np.exp(-np.abs(s) / s0)
    return (1 - e) * np.sign(s), -mu_max * e * s / s0**2, mu_max * e / s0


def magic(s, b, c, d, e):
    x = b * s
    return d * np.sin(c * np.arctan(x - e * (x - np.arctan(x))))


def magic_jac(s, b, c, d, e):
    x = b * s
    xa = x - np.arctan(x)
    g = x - e * xa
    phi = np.arctan(g)
    sin, cos = np.sin(c * phi), np.cos(c * phi)
    dg_dx = 1 - e + e / (1 + x * x)
    k = d * cos * c / (1 + g * g)
    return k * dg_dx * s, d * cos * phi, sin, -k * xa, k * dg_dx * b


FAMILIES = {"tanh": (tanh, tanh_jac), "exp": (exp, exp_jac), "magic": (magic, magic_jac)}


def joint(family):
    """mu = f(1 - r_w/r_w0; theta) over r_w, and its Jacobian [df/dr_w0, df/dtheta]."""
    f, jac = FAMILIES[family]

    def model(rw, rw0, *theta):
        return f(1 - rw / rw0, *theta)

    def jacobian(rw, rw0, *theta):
        parts = jac(1 - rw / rw0, *theta)
        return np.column_stack([parts[-1] * rw / rw0**2, *parts[:-1]])

    return model, jacobian


def start(family, mu_top, slope):
    s0 = mu_top / slope
    if family == "magic":
        c = 1.3
        return [slope / (c * mu_top), c, mu_top, 0.0]
    return [mu_top, s0]


def line_fit(x, y):
    p, cov = curve_fit(lambda x, a, b: a + b * x, x, y, p0=[y[0], 0.0],
                       jac=lambda x, a, b: np.column_stack([np.ones_like(x), x]), method="lm")
    return p, cov


def plateau(family, theta):
    if family == "tanh":
        return theta[0], theta[1] * math.atanh(0.95)
    if family == "exp":
        return theta[0], theta[1] * math.log(20)
    s = 1e-5 * 1e5 ** (np.arange(601) / 600)
    mu = magic(s, *theta)
    k = int(np.argmax(mu))
    lo, hi = 0.0, s[k]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if magic(mid, *theta) < 0.95 * mu[k] else (lo, mid)
    return mu[k], hi


def fit_point(key, rows):
    r_g = key[0]
    rs = radius_sec(r_g)
    w_pri, w_sec, t_pri, t_sec, force = (rows[:, i] for i in range(1, 6))
    rw = w_sec / w_pri
    mu = t_sec * COS_BETA / (2 * force * rs)
    (t_loss, r_t), eq9_cov = line_fit(t_sec, t_pri)
    mu_top = np.sort(np.abs(mu))[::-1][1]
    micro = np.abs(mu) <= 0.5 * mu_top
    (rw0_start, b), _ = line_fit(mu[micro], rw[micro])
    slope = -rw0_start / b
    fits = {}
    for family in FAMILIES:
        model, jacobian = joint(family)
        p0 = [rw0_start, *start(family, mu_top, slope)]
        try:
            p, cov = curve_fit(model, rw, mu, p0=p0, jac=jacobian, method="lm")
        except RuntimeError:
            continue
        resid = mu - model(rw, *p)
        n, k = len(mu), len(p) + 1
        rss = float(resid @ resid)
        aicc = n * math.log(rss / n) + 2 * k + 2 * k * (k + 1) / (n - k - 1)
        mu_max, s_sat = plateau(family, p[1:])
        f = FAMILIES[family][0]
        t_of = lambda s: 2 * force.mean() * f(s, *p[1:]) * rs / COS_BETA
        s_all = 1 - rw / p[0]
        eta = minimize_scalar(lambda s: -(1 - s) * p[0] * t_of(s) / (r_t * t_of(s) + t_loss),
                              bounds=(max(s_all.min(), 1e-6), s_all.max()), method="bounded")
        fits[family] = dict(params=p, stderr=np.sqrt(np.diag(cov)), residuals=resid, aicc=aicc,
                            mu_max=mu_max, slip_saturation=s_sat, slip_eta_max=eta.x, slip_max=s_all.max())
    chosen = min(fits, key=lambda fam: fits[fam]["aicc"])
    return dict(key=key, r_torque=r_t, torque_loss_nm=t_loss, model=chosen, fits=fits)


def tables(points):
    ratios = sorted({p["key"][0] for p in points})
    slip_max = max(p["fits"][p["model"]]["slip_max"] for p in points)
    grid = [k * 0.0005 for k in range(20)] + [k * 0.001 for k in range(10, 30)]
    grid += [k * 0.005 for k in range(6, 1000) if k * 0.005 < slip_max]
    grid = np.array([s for s in grid if s < slip_max] + [slip_max])
    mu_rows, loss_rows = [], []
    forces = np.arange(0, 45_001, 5_000.0)
    for r in ratios:
        ops = [p for p in points if p["key"][0] == r]
        curves = [FAMILIES[p["model"]][0](np.minimum(grid, p["fits"][p["model"]]["slip_max"]),
                                          *p["fits"][p["model"]]["params"][1:]) for p in ops]
        row = np.maximum.accumulate(np.maximum(np.mean(curves, axis=0), 0.0))
        row[0] = 0.0
        mu_rows.append(row)
        (a, b), _ = line_fit(np.array([p["key"][1] for p in ops]), np.array([p["torque_loss_nm"] for p in ops]))
        loss_rows.append(np.maximum(a + b * forces, 0.0))
    return grid, mu_rows, loss_rows


def pipeline(path):
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        data = np.array([[float(row[c]) for c in COLUMNS] for row in reader])
    groups = {}
    for row in data:
        key = (row[0], round(row[5] / 100) * 100.0, round(row[1] / 5) * 5.0)
        groups.setdefault(key, []).append(row)
    points = [fit_point(key, np.array(rows)) for key, rows in sorted(groups.items())]
    return points, tables(points)


def compare(points, doc_path):
    with open(doc_path) as fh:
        doc = json.load(fh)
    worst_resid, worst_param = 0.0, 0.0
    for p, op in zip(points, doc["operating_points"]):
        assert (op["ratio_geometric"], op["force_sec_n"], op["omega_pri_rad_s"]) == p["key"], (op, p["key"])
        assert op["model"] == p["model"], (p["key"], op["model"], p["model"])
        for fam in op["families"]:
            mine = p["fits"][fam["model"]]
            worst_resid = max(worst_resid, float(np.max(np.abs(np.array(fam["residuals"]) - mine["residuals"]))))
            rel = abs(fam["r_speed_no_slip"] / mine["params"][0] - 1)
            rel = max([rel] + [abs(fam["params"][n]["value"] / v - 1)
                               for n, v in zip(sorted(fam["params"]), mine["params"][1:])])
            worst_param = max(worst_param, rel)
    print(f"same chosen model at all {len(points)} operating points")
    print(f"max |residual difference| vs gncvt: {worst_resid:.2e} (mu_eff)")
    print(f"max relative parameter difference vs gncvt: {worst_param:.2e}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("--compare", help="gncvt fit document (JSON) of the same CSV")
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args()
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        points, _ = pipeline(args.csv)
        times.append(time.perf_counter() - t0)
    print(f"scipy pipeline, {len(points)} operating points: median {1e3 * np.median(times):.1f} ms, "
          f"min {1e3 * min(times):.1f} ms over {args.repeat} runs")
    if args.compare:
        compare(points, args.compare)


if __name__ == "__main__":
    main()
