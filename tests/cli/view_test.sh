#!/usr/bin/env bash
# toile view in a real X server (Xvfb), driven by real X events (xdotool): a copy of a simulated
# painting's truth is opened, a key cycles the mode, another shows the boxes, a drag orbits, q
# closes and the screenshot is written. Skips (77) where Xvfb, xdotool or EGL cannot run, saying
# why. Usage: view_test.sh TOILE SOURCE_DIR
set -euo pipefail
toile=$1
source_dir=$2
for tool in Xvfb xdotool; do
  command -v "$tool" > /dev/null || { echo "skip: $tool is not installed (scripts/install-deps installs it)"; exit 77; }
done
work=$(mktemp -d)
display=":$((90 + RANDOM % 400))"
Xvfb "$display" -screen 0 1024x768x24 -nolisten tcp > "$work/xvfb.log" 2>&1 &
xvfb=$!
viewer=
cleanup() {
  [[ -n "$viewer" ]] && kill "$viewer" 2> /dev/null || true
  kill "$xvfb" 2> /dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
export DISPLAY=$display
"$toile" sim generate --config "$source_dir/tests/sim/data/small-rig.yaml" --out "$work/truth" > /dev/null
"$toile" copy --truth "$work/truth" --out "$work/copy" > /dev/null
if ! "$toile" render "$work/copy" --backend gl --width 64 --height 48 -o "$work/probe.png" 2> "$work/probe.log"; then
  echo "skip: the GL backend cannot start here: $(cat "$work/probe.log")"; exit 77
fi
for _ in $(seq 50); do xdotool getmouselocation > /dev/null 2>&1 && break; sleep 0.1; done
TOILE_LOG_LEVEL=info "$toile" view "$work/copy" --width 320 --height 240 --screenshot "$work/shot.png" \
  --close-after 60 > "$work/view.log" 2>&1 &
viewer=$!
window=$(xdotool search --sync --name 'toile view' | head -1)
xdotool key --window "$window" m
sleep 0.5
xdotool key --window "$window" b
sleep 0.5
xdotool mousemove --window "$window" 100 100 mousedown 1 mousemove --window "$window" 120 160 mouseup 1
sleep 0.5
title=$(xdotool getwindowname "$window")
xdotool key --window "$window" q
wait "$viewer"
viewer=
cat "$work/view.log"
echo "title: $title"
grep -q "viewer: mode mesh" "$work/view.log" || { echo "the m key did not change the mode"; exit 1; }
grep -q "viewer: boxes shown" "$work/view.log" || { echo "the b key did not show the boxes"; exit 1; }
[[ "$title" == *"toile view: mesh"* ]] || { echo "the title does not show the mode: $title"; exit 1; }
[[ "$title" != *" 0 deg"* ]] || { echo "the drag did not orbit: $title"; exit 1; }
[[ -s "$work/shot.png" ]] || { echo "no screenshot"; exit 1; }
echo "view: all checks passed"
