#!/usr/bin/env python3
"""χ² of a diagnosed run's polished base fit under two scales of its residuals: each
property's seed-to-seed spread (the diagnosis's), and the share of another packing's
departures that the fit leaves (the departures less their weighted least-squares projection
on the calibration's sensitivities). docs/results/2026-12-24-v0.7.8-unseen.md. Usage:
    scripts/residual_scale.py target/unseen/CASE [...]
"""
import json
import sys


def solve(a, b):
    """a x = b by Gaussian elimination with partial pivoting."""
    n = len(b)
    m = [row[:] + [b[i]] for i, row in enumerate(a)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(m[r][c]))
        m[c], m[p] = m[p], m[c]
        for r in range(c + 1, n):
            f = m[r][c] / m[c][c]
            for k in range(c, n + 1):
                m[r][k] -= f * m[c][k]
    x = [0.0] * n
    for r in reversed(range(n)):
        x[r] = (m[r][n] - sum(m[r][k] * x[k] for k in range(r + 1, n))) / m[r][r]
    return x


def finite(v):
    return v is not None and v == v and abs(v) != float("inf")


def scales(case):
    best = json.load(open(f"{case}/runs/r/best.json"))
    diag = json.load(open(f"{case}/runs/r/diagnosis.json"))
    res = diag["targets_before"]
    spread, jac = best["spread"], best["sensitivity"]["jacobian"]
    w = [r["weight"] for r in res]
    own = [s["std_over_tol"] ** 2 if finite(s["std_over_tol"]) else 0.0 for s in spread]
    used = [j for j, s in enumerate(spread)
            if w[j] > 0 and all(finite(v) for v in s["values"]) and all(finite(v) for v in jac[j])]
    cols = [c for c in range(len(jac[0])) if any(jac[j][c] != 0 for j in used)]
    rows = {j: [jac[j][c] * w[j] ** 0.5 for c in cols] for j in used}
    info = [[sum(rows[j][a] * rows[j][b] for j in used) for b in range(len(cols))]
            for a in range(len(cols))]
    left = own[:]
    samples = len(spread[0]["values"]) - 1
    for j in used:
        left[j] = 0.0
    for k in range(1, samples + 1):
        d = {j: (spread[j]["values"][k] - spread[j]["values"][0]) / res[j]["tol"] * w[j] ** 0.5
             for j in used}
        beta = solve(info, [sum(rows[j][c] * d[j] for j in used) for c in range(len(cols))])
        for j in used:
            rest = d[j] - sum(r * b for r, b in zip(rows[j], beta))
            left[j] += rest * rest / w[j] / samples
    chi2 = lambda s2: sum(w[j] * r["z"] ** 2 / (1 + s2[j])
                          for j, r in enumerate(res) if finite(r["z"]))
    return chi2(own), chi2(left), sum(w), len(cols)


for case in sys.argv[1:]:
    each, share, n, free = scales(case)
    print(f"{case}: χ² {each:.1f} (each property's spread), {share:.1f} (the share a fit "
          f"leaves); weighted n {n:.1f}, {free} free")
