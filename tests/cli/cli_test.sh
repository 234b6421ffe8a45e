#!/usr/bin/env bash
# The toile tool end to end on the small simulated rig: scan, decode, compare with the truth;
# and a bad configuration refused with its key and line. Usage: cli_test.sh TOILE SOURCE_DIR
set -euo pipefail
toile=$1
source_dir=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

sed 's/^scan:$/scan:\n  reflectance: false/' "$source_dir/tests/sim/data/small-rig.yaml" > "$work/rig.yaml"
"$toile" sim scan --config "$work/rig.yaml" --out "$work/session" > "$work/scan.log" 2>&1
"$toile" decode "$work/session" --calibration "$work/session/truth/calibration.yaml" --out "$work/map.exr" \
  --ply "$work/map.ply" --figures "$work/figures" > "$work/decode.log" 2>&1
"$toile" sim compare-map "$work/session" --map "$work/map.exr" | tee "$work/compare.log"
grep -q '^valid: ' "$work/compare.log"
for f in map.exr map.ply figures/depth.png figures/flags.png session/journal.jsonl session/truth/preview.png; do
  [[ -s "$work/$f" ]] || { echo "missing $f"; exit 1; }
done

# A misspelt key: refused, naming the key and its line.
printf 'camera:\n  sensor:\n    bit_dept: 12\n' > "$work/bad.yaml"
if "$toile" sim scan --config "$work/bad.yaml" --out "$work/bad" 2> "$work/bad.log"; then
  echo "a bad configuration was accepted"; exit 1
fi
grep -q "bad.yaml:3:5: unknown key 'camera.sensor.bit_dept'" "$work/bad.log" || { cat "$work/bad.log"; exit 1; }
echo "cli: all checks passed"
