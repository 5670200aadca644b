#!/usr/bin/env bash
# The main job: a local cluster of several nodes renders the built-in session (the paper's
# Figure 9: isovalue changes, a rotation, a zoom, a pan) over the Richtmyer–Meshkov-like volume
# through the page-based DSM — every worker owns 1/N of the bricks and caches a little more, far
# less than the volume — and writes frames, per-frame statistics (CSV) and a plot, and prints the
# average frame rate.
#
# Steps: set up and build; generate the volume (rm, timestep 270) into a bricked dataset
# (docs/generators.md); `vmdsm launch --nodes N -- session …` (docs/sessions.md); plot.
# Usage: bash scripts/demo.sh [output-dir]          (default out/demo)
# Environment: VMDSM_DEMO_SIZE (cube edge, default 256), VMDSM_DEMO_TIMESTEP (0..270, default 270),
#   VMDSM_DEMO_NODES (processes: 1 supervisor + workers, default 5), VMDSM_DEMO_IMAGE (default 256),
#   VMDSM_DEMO_SUBSAMPLE (replay every k-th frame, default 1 = all 560), VMDSM_DEMO_CACHE (default
#   size^3/8 bytes per worker).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake --preset release >/dev/null
cmake --build --preset release --target vmdsm
out=${1:-out/demo}
size=${VMDSM_DEMO_SIZE:-256}
timestep=${VMDSM_DEMO_TIMESTEP:-270}
nodes=${VMDSM_DEMO_NODES:-5}
image=${VMDSM_DEMO_IMAGE:-256}
subsample=${VMDSM_DEMO_SUBSAMPLE:-1}
cache=${VMDSM_DEMO_CACHE:-$(( size * size * size / 8 ))}
mkdir -p "$out"
volume="$out/rm-${size}-t${timestep}.vmdsm"
if [ ! -s "$volume" ]; then
  echo "== vmdsm gen rm --cube $size --timestep $timestep -o $volume"
  ./build/release/vmdsm gen rm --cube "$size" --timestep "$timestep" -o "$volume"
fi
echo "== vmdsm info $volume --isovalue 127.5"
./build/release/vmdsm info "$volume" --isovalue 127.5
rm -rf "$out/frames"
echo "== vmdsm launch --nodes $nodes -- session --dataset $volume --dsm page (builtin:fig9)"
./build/release/vmdsm launch --nodes "$nodes" -- session --dataset "$volume" \
  --session builtin:fig9 --frames-subsample "$subsample" --dsm page --cache-bytes "$cache" \
  --width "$image" --height "$image" --threads 2 --quiet \
  --csv "$out/session.csv" --frames-dir "$out/frames" --frames-every 20 --save-session "$out/session.jsonl" \
  | sed 's/^\[0\] //'
echo "== plot"
"$(command -v /usr/bin/python3 || command -v python3)" bench/plot_session.py "$out/session.csv" "$out/session.png" \
  --title "page DSM, $((nodes - 1)) workers, rm ${size}^3 t=$timestep, ${image}x${image}" || true
echo "frames: $out/frames/  statistics: $out/session.csv  plot: $out/session.png"
