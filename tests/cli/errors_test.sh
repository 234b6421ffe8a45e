#!/usr/bin/env bash
# The mistakes a new user makes, each answered clearly and before any work: an unknown command
# named with the nearest ones, every missing flag at once, a calibration of another camera and an
# output folder that cannot be written refused up front, "done" never printed after an error,
# the X display named as it is, and help that says what runs.
# Usage: errors_test.sh TOILE TOILED SOURCE_DIR
set -euo pipefail
toile=$1
toiled=$2
source_dir=$3
work=$(mktemp -d)
trap 'chmod -R u+w "$work"; rm -rf "$work"' EXIT
cd "$work"

expect_fail() {  # expect_fail NAME REGEX COMMAND...: fails (not 0), stderr matches REGEX
  local name=$1 regex=$2
  shift 2
  local status=0
  "$@" > "$name.out" 2> "$name.err" || status=$?
  [[ $status != 0 ]] || { echo "$name: succeeded"; exit 1; }
  grep -Eq -- "$regex" "$name.err" || { echo "$name: stderr lacks /$regex/:"; cat "$name.err"; exit 1; }
}

expect_fail typo "'scna' is not a 'toile' command \(the nearest: scan\)" "$toile" scna
expect_fail typo_help "'nonsense' is not a 'toile' command" "$toile" nonsense --help
expect_fail sub_typo "'scna' is not a 'toile sim' command \(the nearest: scan\)" "$toile" sim scna
expect_fail nothing "give a command: 'toile --help' lists them" "$toile"
expect_fail missing "missing" "$toile" fit
for flag in RECORDING --heightfield --calibration --out; do
  grep -q -- "toile fit $flag" missing.err || { echo "missing: $flag not listed"; cat missing.err; exit 1; }
done
if "$toile" view --help | grep -q -- '--backend'; then echo "view --help offers a --backend"; exit 1; fi

# A recording of the small rig, and its calibration said to be of a 640 x 512 camera.
"$toile" sim scan --config "$source_dir/etc/sim-rig-small.yaml" --geometry-only --out one > scan.log 2>&1 ||
  { cat scan.log; exit 1; }
sed -e '/^camera:/,/^[a-z]/{s/^\(   *\)width: 200$/\1width: 640/;s/^\(   *\)height: 160$/\1height: 512/}' \
  one/truth/calibration.yaml > other.yaml
cmp -s one/truth/calibration.yaml other.yaml && { echo "the calibration was not changed"; exit 1; }
start=$(date +%s%N)
expect_fail wrong_calibration "its frames are 200x160 .*, the camera of the calibration is 640x512" \
  "$toile" decode one --calibration other.yaml --out map.exr
elapsed_ms=$((($(date +%s%N) - start) / 1000000))
[[ $elapsed_ms -lt 3000 ]] || { echo "the wrong calibration was found after $elapsed_ms ms"; exit 1; }
if grep -q "done" wrong_calibration.err; then echo "'done' after an error:"; cat wrong_calibration.err; exit 1; fi

mkdir locked && chmod a-w locked
if [[ $(id -u) != 0 ]]; then  # root writes anywhere
  expect_fail unwritable "--out 'locked/map.exr'|--out 'locked': cannot write there" \
    "$toile" decode one --calibration one/truth/calibration.yaml --out locked/map.exr
fi
mkdir empty
expect_fail no_heightfield "heightfield.exr" \
  "$toile" fit one --heightfield empty/ --calibration one/truth/calibration.yaml --out fit/
if grep -q ": done in" no_heightfield.err; then echo "'done' after an error:"; cat no_heightfield.err; exit 1; fi

"$toile" sim generate --config "$source_dir/etc/sim-rig-small.yaml" --out truth > generate.log 2>&1
"$toile" copy --truth truth --out copy > copy.log 2>&1 || { cat copy.log; exit 1; }
DISPLAY=:97 expect_fail display "cannot open the X display ':97' \(DISPLAY\)" "$toile" view copy
env -u DISPLAY "$toile" view copy > nodisplay.out 2> nodisplay.err || true
grep -q "DISPLAY is not set" nodisplay.err || { cat nodisplay.err; exit 1; }

"$toiled" --config "$source_dir/etc/rig.example.yaml" --check-config | grep -q "no device was opened"
echo "errors: all checks passed"
