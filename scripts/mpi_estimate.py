#!/usr/bin/env python3
"""Paper estimate of the LdB calibration's wall time on R MPI ranks (one core each).

Inputs: the sequence of simulating batches of the v0.6.0 LdB main command
(docs/results/2026-12-18-ldb-batches.json: each batch's tests, one entry per job), the mean
wall of each test in that run at 4 mm grains, and the measured cost ratio 3.2 mm / 4 mm.
A batch of work W whose longest job takes t_max ends after max(t_max, W / R) on R ranks
(the lower bound of any schedule; list scheduling stays within t_max of it).

Since the envelope runs as one job per σ3 (three in targets/ldb.json), its cost is split into
three parts; their shares are not measured, so the estimate takes them equal (the σ3 = 20 MPa
part, the longest, is then underestimated). `--whole-envelope` gives the estimate for one job.
"""
import json
import pathlib
import sys

BATCHES = pathlib.Path(__file__).parent.parent / "docs/results/2026-12-18-ldb-batches.json"
# Mean wall per simulation in runs/ldb-v060b (v0.6.0, 4 mm, 2 threads on a 2-core EPYC).
T_4MM = {"ucs": 4.35, "brazilian": 1.73, "cscbd-i": 0.94, "envelope": 58.0,
         "permeability": 23.2, "poroelastic": 3.6}
# `calibrate bench --targets` at 3.2 mm over 4 mm, one thread: 83.3 s / 38.9 s.
GRAIN_RATIO = 83.318 / 38.930


def main(seeds=5, envelope_parts=3, ranks=(1, 8, 16, 32, 64, 256)):
    t = {k: v * GRAIN_RATIO for k, v in T_4MM.items()}
    t["envelope"] /= envelope_parts
    batches = [
        [j for test in b["tests"] for j in [test] * (envelope_parts if test == "envelope" else 1)]
        for b in json.loads(BATCHES.read_text())
    ]

    def wall(r):
        return sum(max(max(t[j] for j in b), seeds * sum(t[j] for j in b) / r) for b in batches)

    work = sum(seeds * sum(t[j] for j in b) for b in batches)
    path = sum(max(t[j] for j in b) for b in batches)
    print(f"{len(batches)} batches, {sum(map(len, batches)) * seeds} jobs, "
          f"{work / 3600:.1f} core-hours; critical path {path / 60:.0f} min")
    print("| ranks | wall (min) | speed-up | efficiency |\n|---|---|---|---|")
    for r in ranks:
        print(f"| {r} | {wall(r) / 60:.0f} | {wall(1) / wall(r):.1f} | {wall(1) / wall(r) / r:.2f} |")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    main(seeds=int(args[0]) if args else 5,
         envelope_parts=1 if "--whole-envelope" in sys.argv else 3)
