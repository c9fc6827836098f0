#!/usr/bin/env bash
# The README's table of recordings the test suite does not hold: each case synthesised with
# hidden physics (other magnitudes, noise levels and combinations than tests/diagnosis.rs),
# calibrated with the base model, then diagnosed. Needs python3 (to free the case's
# parameters in the recordings). Usage: scripts/unseen.sh [CASE ...] (default: all), from the
# repository root after `cargo build --release` (or with CALIBRATE=path/to/binary); results
# in target/unseen/CASE/.
set -euo pipefail
bin=${CALIBRATE:-$(pwd)/target/release/calibrate}
root=$(pwd)/target/unseen
closure_params='{"contact": {"stiffness_n": 3.0, "tensile_mpa": 14.0}}'

# name | truth params | physics | noise | tests | grain mm | sigma3 | free parameters
cases=(
  "closure3|$closure_params|crack_closure=3|0.02|ucs,poroelastic|8||contact.stiffness_n contact.tensile_mpa"
  "closure10|$closure_params|crack_closure=10|0.01|ucs,poroelastic,brazilian|8||contact.stiffness_n contact.tensile_mpa"
  "storage8|{}|matrix_storage=0.008|0.01|poroelastic|8||contact.stiffness_n hydraulics.a0_um"
  "bilinear04|{}|bilinear_envelope=0.4|0.01|ucs,envelope|8|5,20,40|contact.tensile_mpa contact.cc_tc"
  "dilation25|{}|shear_dilation=25|0.01|ucs,brazilian|8||contact.tensile_mpa"
  "hetero06|{}|heterogeneity=0.6|0.01|ucs,brazilian|6||contact.tensile_mpa"
  "closure6-bilinear05|$closure_params|crack_closure=6,bilinear_envelope=0.5|0.01|ucs,poroelastic,envelope|8|5,20,40|contact.stiffness_n contact.tensile_mpa contact.cc_tc"
  "closure6-dilation20|$closure_params|crack_closure=6,shear_dilation=20|0.01|ucs,poroelastic,brazilian|8||contact.stiffness_n contact.tensile_mpa"
  "storage4-bilinear06|{}|matrix_storage=0.004,bilinear_envelope=0.6|0.01|poroelastic,ucs,envelope|8|5,20,40|contact.stiffness_n hydraulics.a0_um contact.tensile_mpa contact.cc_tc"
  "closure5-hetero05|$closure_params|crack_closure=5,heterogeneity=0.5|0.01|ucs,brazilian,poroelastic|6||contact.stiffness_n contact.tensile_mpa"
  "platen025|{}|platen_friction=0.25|0.01|ucs,brazilian|8||contact.tensile_mpa contact.cc_tc"
  "platen015-noise2|{}|platen_friction=0.15|0.02|ucs,brazilian,poroelastic|8||contact.stiffness_n contact.tensile_mpa contact.cc_tc"
  "platen015-seed2|{}|platen_friction=0.15|0.01|ucs,brazilian|8||contact.tensile_mpa contact.cc_tc"
  "platen015-6mm|{}|platen_friction=0.15|0.01|ucs,brazilian|6||contact.tensile_mpa contact.cc_tc"
  "platen008|{}|platen_friction=0.08|0.01|ucs,brazilian|8||contact.tensile_mpa contact.cc_tc"
  "closure6-platen015|$closure_params|crack_closure=6,platen_friction=0.15|0.01|ucs,poroelastic|8||contact.stiffness_n contact.tensile_mpa"
  "none-noise2|{\"contact\": {\"stiffness_n\": 4.0, \"tensile_mpa\": 15.0}}||0.02|ucs,brazilian,poroelastic|8||contact.stiffness_n contact.tensile_mpa"
  "none-noise3|{}||0.03|ucs,brazilian,poroelastic,envelope|8|5,20,40|contact.stiffness_n contact.tensile_mpa contact.cc_tc"
)

for line in "${cases[@]}"; do
  IFS='|' read -r name params physics noise tests grain sigma3 free <<<"$line"
  if [ $# -gt 0 ] && [[ ! " $* " =~ " $name " ]]; then continue; fi
  dir=$root/$name
  rm -rf "$dir" && mkdir -p "$dir" && cd "$dir"
  echo "$params" > truth.json
  seed=1
  [[ $name == *seed2 ]] && seed=2
  args=(synth --params truth.json --grain-size "$grain" --noise "$noise" --tests "$tests"
        --seed "$seed" --out rec.json --truth truth-out.json)
  [ -n "$physics" ] && args+=(--physics "$physics")
  [ -n "$sigma3" ] && args+=(--sigma3 "$sigma3")
  "$bin" "${args[@]}"
  python3 - "$free" <<'PY'
import json, sys
free = sys.argv[1].split()
rec = json.load(open("rec.json"))
for p in rec["parameters"]:
    p["free"] = p["name"] in free
json.dump(rec, open("rec.json", "w"))
PY
  start=$(date +%s)
  "$bin" --targets rec.json --run r --max-evals 16 --no-diagnose --quiet > /dev/null
  "$bin" diagnose runs/r --max-evals 12 --json --quiet > diagnosis.json
  python3 - "$name" "$(( $(date +%s) - start ))" <<'PY'
import json, sys
d = json.load(open("diagnosis.json"))
acc = d.get("accepted") or []
found = {i["mechanism"]: f'{i["value"]:.4g} ({i["low"]:.3g}-{i["high"]:.3g})' for i in d.get("intervals", [])}
found = found or {k: round(v, 4) for k, v in d["params"].items() if k.startswith("physics.") and v}
print(f"{sys.argv[1]}: accepted {acc}; recovered {found}; misfit {d['misfit_before']:.3g} -> {d['misfit_after']:.3g}; BIC {d['bic_before']:.1f} -> {d['bic_after']:.1f}; {sys.argv[2]} s")
print("  " + d["verdict"][:300])
PY
  cd - > /dev/null
done
