#!/usr/bin/env bash
# The toile tool end to end on the small simulated rig: scan, decode, compare with the truth,
# heightfield, calibration (camera, projector, arm, radiometry), localisation, reflectance fit, RTI export and import,
# the digital copy, a rendering and the mesh export; and bad input refused by name (a configuration key and its line, a file). Usage: cli_test.sh TOILE SOURCE_DIR
set -euo pipefail
toile=$1
source_dir=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

sed 's/^scan:$/scan:\n  reflectance: false/' "$source_dir/tests/sim/data/small-rig.yaml" > "$work/rig.yaml"
"$toile" sim scan --config "$work/rig.yaml" --out "$work/session" > "$work/scan.log" 2>&1
"$toile" decode "$work/session" --calibration "$work/session/truth/calibration.yaml" --out "$work/map.exr" \
  --ply "$work/map.ply" --figures "$work/figures" > "$work/decode.log" 2>&1
"$toile" sim compare-map "$work/session" --map "$work/map.exr" --errors "$work/errors.png" \
  --normal-errors "$work/normal-errors.png" | tee "$work/compare.log"
grep -q '^valid: ' "$work/compare.log"
grep -q '^normals at the camera.s pixels: RMS .*99th' "$work/compare.log"
for f in errors.png normal-errors.png map.exr map.ply figures/depth.png figures/flags.png session/journal.jsonl session/truth/preview.png; do
  [[ -s "$work/$f" ]] || { echo "missing $f"; exit 1; }
done

# The heightfield of that map, with its figures; a file that is not a 3D map is refused by name.
"$toile" heightfield "$work/map.exr" --out "$work/copy" --figures "$work/hf-figures" | tee "$work/heightfield.log"
grep -q '^boxes: ' "$work/heightfield.log"
for f in copy/heightfield.exr copy/relief.json copy/canvas_mask.png hf-figures/boxes.png hf-figures/heights.png; do
  [[ -s "$work/$f" ]] || { echo "missing $f"; exit 1; }
done
if "$toile" heightfield "$work/copy/heightfield.exr" --out "$work/copy2" 2> "$work/hf-bad.log"; then
  echo "a heightfield was taken for a 3D map"; exit 1
fi
grep -q "heightfield.exr" "$work/hf-bad.log" || { cat "$work/hf-bad.log"; exit 1; }
printf 'relief:\n  delta0: 1.5\n' > "$work/hf-bad.yaml"
if "$toile" heightfield "$work/map.exr" --out "$work/copy3" --options "$work/hf-bad.yaml" 2> "$work/hf-bad2.log"; then
  echo "delta0 = 1.5 was accepted"; exit 1
fi
grep -q "relief.delta0" "$work/hf-bad2.log" || { cat "$work/hf-bad2.log"; exit 1; }

# A calibration scan of the same rig, and the camera and projector calibrated from it; a
# recording without a calibration stream is refused, saying what to record.
"$toile" sim scan --plan calibration --config "$work/rig.yaml" --out "$work/calibration" > "$work/cal-scan.log" 2>&1
printf 'calibration:\n  detection: {min_corners: 6}\n' > "$work/cal-options.yaml"
"$toile" calibrate projector "$work/calibration" --options "$work/cal-options.yaml" --out "$work/cal/calibration.yaml" \
  --figures "$work/cal-figures" | tee "$work/calibrate.log"
grep -q '^projector reprojection RMS ' "$work/calibrate.log"
for f in cal/calibration.yaml cal-figures/corners_pose00.png; do
  [[ -s "$work/$f" ]] || { echo "missing $f"; exit 1; }
done
# The camera localised from the reference scan itself: the identity, near enough.
"$toile" localise "$work/session" --map "$work/map.exr" --calibration "$work/session/truth/calibration.yaml" \
  --out "$work/pose.yaml" | tee "$work/localise.log"
grep -q '^correspondences ' "$work/localise.log"
grep -q 'format: toile-pose' "$work/pose.yaml" || { cat "$work/pose.yaml"; exit 1; }
if "$toile" calibrate camera "$work/session" --out "$work/cal2.yaml" 2> "$work/cal-bad.log"; then
  echo "a scan without a board was calibrated"; exit 1
fi
grep -q "no 'calibration' stream" "$work/cal-bad.log" || { cat "$work/cal-bad.log"; exit 1; }

# The light arm and the radiometry (the default hemisphere plan, the sphere in three places),
# each added to the calibration file; a recording without an arm stream is refused.
sed '/^  rings:/,/^    - {elevation_deg: 60, count: 2}/d' "$source_dir/tests/sim/data/small-rig.yaml" |
  sed 's/^  white_target_size_mm: 30$/&\n  sphere_positions_mm: [[0, 0, 6], [6, -3, 6], [-6, 3, 6]]/' > "$work/arm-rig.yaml"
"$toile" sim scan --plan arm --config "$work/arm-rig.yaml" --out "$work/arm" > "$work/arm-scan.log" 2>&1
cp "$work/arm/truth/calibration.yaml" "$work/rig.cal.yaml"
"$toile" calibrate arm "$work/arm" --calibration "$work/rig.cal.yaml" --out "$work/rig.cal.yaml" \
  --figures "$work/arm-figures" | tee "$work/arm.log"
grep -q '^highlight RMS ' "$work/arm.log"
test -s "$work/arm-figures/arm_sphere00.png"
"$toile" sim scan --plan radiometry --config "$work/arm-rig.yaml" --out "$work/radiometry" > "$work/rad-scan.log" 2>&1
"$toile" calibrate radiometry "$work/radiometry" --calibration "$work/rig.cal.yaml" --out "$work/rig.cal.yaml" \
  --figures "$work/rad-figures" | tee "$work/radiometry.log"
grep -q '^lamp scale at setting ' "$work/radiometry.log"
test -s "$work/rad-figures/radiometry_ratio.png"
grep -q '^arm:' "$work/rig.cal.yaml" && grep -q '^radiometry:' "$work/rig.cal.yaml" || { cat "$work/rig.cal.yaml"; exit 1; }
if "$toile" calibrate arm "$work/session" --calibration "$work/rig.cal.yaml" --out "$work/x.yaml" 2> "$work/arm-bad.log"; then
  echo "a scan without the sphere calibrated the arm"; exit 1
fi
grep -q "no 'arm' stream" "$work/arm-bad.log" || { cat "$work/arm-bad.log"; exit 1; }
"$toile" calibrate radiometry --help | grep -q 'Example: toile sim scan --plan radiometry'
# toile verify on a scan without the artefacts: refused, saying what to record.
if "$toile" verify "$work/session" --calibration "$work/rig.cal.yaml" --out "$work/verify" 2> "$work/verify-bad.log"; then
  echo "a scan without the artefacts was verified"; exit 1
fi
grep -q "no 'verify' stream" "$work/verify-bad.log" || { cat "$work/verify-bad.log"; exit 1; }
"$toile" verify --help | grep -q 'Example: toile sim scan --plan verify'

# The reflectance of the painting (the default hemisphere plan) fitted on the measured heightfield
# with the calibrated arm and radiometry; a scan without lamp frames is refused, saying so.
"$toile" sim scan --reflectance-only --config "$work/arm-rig.yaml" --out "$work/reflectance" > "$work/refl-scan.log" 2>&1
"$toile" fit "$work/reflectance" --heightfield "$work/copy" --calibration "$work/rig.cal.yaml" \
  --out "$work/fit" --holdout 8 --figures "$work/fit-figures" | tee "$work/fit.log"
grep -q 'texels fitted' "$work/fit.log"
for f in fit/rho_d.exr fit/rho_s.exr fit/lobe.exr fit/fit.exr fit/reflectance.json fit-figures/rho_d.png fit-figures/k.png; do
  [[ -s "$work/$f" ]] || { echo "missing $f"; exit 1; }
done
if "$toile" fit "$work/session" --heightfield "$work/copy" --calibration "$work/rig.cal.yaml" --out "$work/fit2" 2> "$work/fit-bad.log"; then
  echo "a scan without lamp frames was fitted"; exit 1
fi
grep -q "no reflectance stream" "$work/fit-bad.log" || { cat "$work/fit-bad.log"; exit 1; }
# The same scan as an RTI capture, imported back and fitted; a .lp whose count is wrong is refused
# by its line.
"$toile" export-rti "$work/reflectance" --heightfield "$work/copy" --calibration "$work/rig.cal.yaml" \
  --out "$work/rti" | tee "$work/export-rti.log"
grep -q '^64 images and ' "$work/export-rti.log"
"$toile" import-rti "$work/rti/lights.lp" --out "$work/rti-fit" --holdout 8 --figures "$work/rti-figures" | tee "$work/import-rti.log"
grep -q '^held-out PSNR: Lafortune ' "$work/import-rti.log"
for f in rti/light_000.png rti-fit/normals.png rti-fit/ptm.exr rti-fit/rho_d.exr rti-fit/rti.json rti-figures/rho_d.png; do
  [[ -s "$work/$f" ]] || { echo "missing $f"; exit 1; }
done
sed '1s/.*/65/' "$work/rti/lights.lp" > "$work/rti/bad.lp"
if "$toile" import-rti "$work/rti/bad.lp" --out "$work/rti-bad" 2> "$work/rti-bad.log"; then
  echo "a .lp with a wrong count was imported"; exit 1
fi
grep -q "bad.lp:1: the count says 65 images, the file lists 64" "$work/rti-bad.log" || { cat "$work/rti-bad.log"; exit 1; }

# The digital copy of the measured chain (heightfield + fit), a picture of it and its mesh; a
# damaged copy is refused by the file's name.
"$toile" copy --heightfield "$work/copy" --reflectance "$work/fit" --out "$work/dcopy" | tee "$work/dcopy.log"
grep -q 'bytes a texel' "$work/dcopy.log"
"$toile" render "$work/dcopy" --mode adaptive --backend cpu --view framed --angle grazing --light 135,45 \
  --width 160 --height 120 -o "$work/render.png" | tee "$work/render.log"
"$toile" export-mesh "$work/dcopy" --ply "$work/painting.ply" --gltf "$work/painting.glb" --step 2
for f in render.png painting.ply painting.glb dcopy/manifest.json dcopy/geometry.exr; do
  [[ -s "$work/$f" ]] || { echo "missing $f"; exit 1; }
done
if "$toile" render "$work/dcopy" --ratio guess -o "$work/bad.png" 2> "$work/ratio-bad.log"; then
  echo "an unknown blend ratio was taken"; exit 1
fi
grep -q -- "--ratio guess: must be one of parallax, ib_over_ci" "$work/ratio-bad.log" || { cat "$work/ratio-bad.log"; exit 1; }
head -c 100 "$work/dcopy/lobe.exr" > "$work/lobe.part" && mv "$work/lobe.part" "$work/dcopy/lobe.exr"
if "$toile" render "$work/dcopy" -o "$work/bad.png" 2> "$work/copy-bad.log"; then
  echo "a truncated copy was rendered"; exit 1
fi
grep -q "lobe.exr" "$work/copy-bad.log" || { cat "$work/copy-bad.log"; exit 1; }

# A misspelt key: refused, naming the key and its line.
printf 'camera:\n  sensor:\n    bit_dept: 12\n' > "$work/bad.yaml"
if "$toile" sim scan --config "$work/bad.yaml" --out "$work/bad" 2> "$work/bad.log"; then
  echo "a bad configuration was accepted"; exit 1
fi
grep -q "bad.yaml:3:5: unknown key 'camera.sensor.bit_dept'" "$work/bad.log" || { cat "$work/bad.log"; exit 1; }
echo "cli: all checks passed"
