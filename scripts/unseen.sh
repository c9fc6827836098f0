#!/usr/bin/env bash
# The diagnosis on recordings the test suite does not hold, run as a user would (issue 22's
# protocol): each case synthesised with hidden physics on the model's default test set, its
# truth off the file's initial values, the fit on another specimen than the recordings'
# (synth's default), every parameter free, then `calibrate --no-diagnose` and
# `calibrate diagnose` with their defaults. Needs python3 (for the summary). Usage:
#   scripts/unseen.sh [CASE ...]        (default: every case)
# from the repository root after `cargo build --release` (or CALIBRATE=path/to/binary);
# GRAIN=mm sets the grain size (default 6: no coarser for the table); REDIAGNOSE=1 keeps a
# case's recordings and calibration from an earlier run and diagnoses them again;
# RECALIBRATE=1 keeps the recordings and resumes the calibration from its log (every
# simulation it holds reused: for a change to the evidence or the diagnosis, not to the
# simulator), then diagnoses. Results in
# target/unseen/CASE/, one summary line per case on stdout, the tally of the cases run at
# the end.
set -euo pipefail
bin=${CALIBRATE:-$(pwd)/target/release/calibrate}
root=$(pwd)/target/unseen
grain=${GRAIN:-6}
# The truth's base model, off every initial value synth writes (its apertures aside: synth
# records with the default ones).
truth='{"contact": {"stiffness_n": 4.0, "ks_kn": 0.45, "tensile_mpa": 15.0, "cc_tc": 1.8,
        "phi_c_deg": 44.0, "phi_res_deg": 23.0, "kic_scale": 1.6}}'

slippery='{"tensile_mpa": 8.0, "phi_c_deg": 20.0, "phi_res_deg": 10.0}'
soft='{"stiffness_n": 0.5}'
weak='{"tensile_mpa": 6.0}'
# The truth's boundaries of biotite with every mineral given `fields` (JSON).
biotite() {
  local t='k_feldspar-biotite plagioclase-biotite quartz-biotite biotite-biotite'
  python3 -c 'import json, sys; print(json.dumps({"types": {t: json.loads(sys.argv[1]) for t in sys.argv[2:]}}))' "$1" $t
}
# name | physics | noise [| the truth's further fields, JSON: physics outside the catalogue]
cases=(
  "none|<none>|0.02"
  "closure3|crack_closure=3|0.02"
  "closure10|crack_closure=10|0.01"
  "storage8|matrix_storage=0.008|0.01"
  "bilinear04|bilinear_envelope=0.4|0.01"
  "dilation25|shear_dilation=25|0.01"
  "hetero06|heterogeneity=0.6|0.01"
  "platen015|platen_friction=0.15|0.01"
  "closure6-dilation20|crack_closure=6,shear_dilation=20|0.01"
  "storage4-bilinear06|matrix_storage=0.004,bilinear_envelope=0.6|0.01"
  # 1.5 times the limits the none case stated at v0.7.3 (closure from 1.56, storage from
  # 0.00210) and, for closure, at v0.7.4 (from 1.08; storage 0.00212).
  "closure-at-limit|crack_closure=2.34|0.02"
  "storage-at-limit|matrix_storage=0.00315|0.02"
  "closure-at-limit-074|crack_closure=1.62|0.02"
  # Outside the catalogue: the boundaries with biotite weaker than the rest, which the
  # fit's parameters, set for every contact type at once, cannot say.
  "outside-weak-biotite|<none>|0.01|$(biotite "$weak")"
  # ... and weak and slippery: their friction, which no mechanism of the catalogue varies
  # by mineral, well below the rest's.
  "outside-slippery-biotite|<none>|0.01|$(biotite "$slippery")"
  # ... and soft: a stiffness contrast between minerals' boundaries.
  "outside-soft-biotite|<none>|0.01|$(biotite "$soft")"
  # A mechanism of the catalogue beside physics outside it.
  "storage4-weak-biotite|matrix_storage=0.004|0.01|$(biotite "$weak")"
  "closure5-soft-biotite|crack_closure=5|0.01|$(biotite "$soft")"
  # Larger than the absorbed ones above, and two at once.
  "bilinear06|bilinear_envelope=0.6|0.01"
  "platen03|platen_friction=0.3|0.01"
  "hetero04-closure4|heterogeneity=0.4,crack_closure=4|0.01"
  "storage5-platen02|matrix_storage=0.005,platen_friction=0.2|0.01"
)

ran=()
for line in "${cases[@]}"; do
  IFS='|' read -r name physics noise extra <<<"$line"
  if [ $# -gt 0 ] && [[ ! " $* " =~ " $name " ]]; then continue; fi
  ran+=("$name")
  dir=$root/$name
  start=$(date +%s)
  if [ -n "${REDIAGNOSE:-}${RECALIBRATE:-}" ] && [ -f "$dir/runs/r/best.json" ]; then
    cd "$dir"
    [ -n "${RECALIBRATE:-}" ] && "$bin" --resume runs/r --quiet > /dev/null
  else
    rm -rf "$dir" && mkdir -p "$dir" && cd "$dir"
    echo "$truth" > truth.json
    if [ -n "$extra" ]; then
      python3 -c 'import json, sys; t = json.load(open("truth.json")); t.update(json.loads(sys.argv[1])); json.dump(t, open("truth.json", "w"))' "$extra"
    fi
    args=(synth --params truth.json --grain-size "$grain" --noise "$noise"
          --out rec.json --truth truth-out.json)
    [ "$physics" != "<none>" ] && args+=(--physics "$physics")
    "$bin" "${args[@]}"
    start=$(date +%s)
    "$bin" --targets rec.json --run r --no-diagnose --quiet > /dev/null
  fi
  "$bin" diagnose runs/r --json --quiet > diagnosis.json
  python3 - "$name" "$(( $(date +%s) - start ))" <<'PY'
import json, sys
name, wall = sys.argv[1], sys.argv[2]
d = json.load(open("diagnosis.json"))
truth = json.load(open("truth-out.json"))
hidden = {m: truth["params"]["physics"][m] for m in truth["physics"]}
accepted = d.get("accepted") or []
# Ranked first by score in round one (the confirmed ranking puts rejected refits last).
rounds = d.get("rounds") or [{}]
first = (rounds[0].get("candidates") or [{}])[0].get("mechanism")
rows = []
for i in d.get("intervals", []):
    t = hidden.get(i["mechanism"])
    holds = t is not None and i["low"] <= t <= i["high"]
    rows.append(f'{i["mechanism"]} {i["value"]:.4g} ({i["low"]:.3g}–{i["high"]:.3g}; truth {t}; {"holds" if holds else "misses"})')
conv = json.load(open("runs/r/best.json")).get("convergence") or {}
print(f"{name}: hidden {hidden or 'nothing'}; ranked first {first}; accepted {accepted}; "
      f"{'; '.join(rows) or 'no interval'}; misfit {d['misfit_before']:.3g} → {d['misfit_after']:.3g}; "
      f"BIC {d['bic_before']:.1f} → {d['bic_after']:.1f}; calibration "
      f"{'still falling' if conv.get('still_falling') else 'levelled off'}; {wall} s")
print("  " + d["verdict"][:300])
tally = {"case": name, "hidden": sorted(hidden), "accepted": accepted,
         "found_first": first in hidden and first in accepted,
         "false_alarms": [m for m in accepted if m not in hidden],
         "intervals": len(rows), "holding": sum("holds" in r for r in rows),
         "within_25": sum(abs(i["value"] / hidden[i["mechanism"]] - 1) <= 0.25
                          for i in d.get("intervals", []) if hidden.get(i["mechanism"]))}
json.dump(tally, open("tally.json", "w"))
PY
  cd - > /dev/null
done

# The tally of the cases this invocation ran (older results under target/unseen stay out).
python3 - "$root" "${ran[@]}" <<'PY'
import json, sys
t = [json.load(open(f"{sys.argv[1]}/{name}/tally.json")) for name in sys.argv[2:]]
hidden = [x for x in t if x["hidden"]]
print(f"tally over {len(t)} cases: hidden mechanism ranked first and accepted in "
      f"{sum(x['found_first'] for x in hidden)} of {len(hidden)}; false alarms "
      f"{sum(len(x['false_alarms']) for x in t)}; intervals holding the truth "
      f"{sum(x['holding'] for x in t)} of {sum(x['intervals'] for x in t)}; recovered within "
      f"25 % {sum(x.get('within_25', 0) for x in t)} of {sum(x['intervals'] for x in t)}")
PY
