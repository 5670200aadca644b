#!/bin/bash
# Timestep changes and animation over a time series from files (docs/sessions.md, "Timestep
# changes: measured"): writes STEPS timesteps of the RM-like volume as NRRD files
# (bench/gen_rm_series), bricks them as one series (vmdsm brick PATTERN --timesteps), and plays
# an animation over the steps (the camera still, every frame the next step, ROUNDS times over the
# steps) at WxH on a loopback cluster of NODES processes in each DSM mode; then the same frames
# without changes (every frame the last step) as the baseline. Prints per mode the median
# timestep-change time (the CSV's timestep_s), the median frame time, and the animation's frames
# per second = frames / (sum of frame times + sum of change times).
#
#   bash bench/series_bench.sh [--cube 256] [--nodes 3] [--size 512] [--rounds 3] [--dir D]
set -euo pipefail
cube=256 nodes=3 size=512 rounds=3 dir=${TMPDIR:-/var/tmp} vmdsm=build/release/vmdsm
gen=build/release/bench/gen_rm_series
while [ $# -gt 0 ]; do
    case "$1" in
        --cube) cube=$2; shift 2 ;;
        --nodes) nodes=$2; shift 2 ;;
        --size) size=$2; shift 2 ;;
        --rounds) rounds=$2; shift 2 ;;
        --dir) dir=$2; shift 2 ;;
        --vmdsm) vmdsm=$2; shift 2 ;;
        *) echo "unknown option $1" >&2; exit 2 ;;
    esac
done
work=$(mktemp -d "$dir/series_bench.XXXXXX")
trap 'rm -rf "$work"' EXIT
steps=(0 90 180 270)
"$gen" --cube "$cube" --timesteps "${steps[@]}" --out "$work/rm_%03d.nrrd" >/dev/null
"$vmdsm" brick "$work/rm_%03d.nrrd" --timesteps 0:270:90 -o "$work/rm.vmdsm" --quiet
c=$(python3 -c "print(($cube-1)/2)")
cam="\"camera\": {\"eye\": [$(python3 -c "c=$c; print(f'{c+2.2*$cube}, {c-1.4*$cube}, {c+1.1*$cube}')")], \"target\": [$c, $c, $c], \"up\": [0, 0, 1], \"fovy\": 40}, \"isovalue\": 128"
: > "$work/anim.jsonl"; : > "$work/still.jsonl"
for ((r = 0; r < rounds; r++)); do
    for t in "${steps[@]}"; do
        echo "{$cam, \"timestep\": $t}" >> "$work/anim.jsonl"
        echo "{$cam, \"timestep\": 270}" >> "$work/still.jsonl"
    done
done
echo "series: ${#steps[@]} steps of ${cube}^3 uint8, $nodes processes ($((nodes - 1)) workers), ${size}x${size}, $((rounds * ${#steps[@]})) frames; load $(cut -d' ' -f1-3 /proc/loadavg)"
printf "%-11s %-9s %12s %12s %10s\n" mode session "change_ms" "frame_ms" "f/s"
for mode in page object replicated; do
    extra=()
    [ "$mode" = object ] && extra=(--access many)
    for s in anim still; do
        "$vmdsm" launch --nodes "$nodes" --timeout 600 -- session --dataset "$work/rm.vmdsm" \
            --session "$work/$s.jsonl" --width "$size" --height "$size" --dsm "$mode" \
            "${extra[@]}" --csv "$work/$mode-$s.csv" --quiet >/dev/null 2>"$work/$mode-$s.log" ||
            { cat "$work/$mode-$s.log" >&2; exit 1; }
        python3 - "$work/$mode-$s.csv" "$mode" "$s" <<'PY'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
secs = [float(r["seconds"]) for r in rows]
ts = [float(r["timestep_s"]) for r in rows]
changes = [t for t in ts if t > 0] or [0.0]
print("%-11s %-9s %12.1f %12.1f %10.2f" % (sys.argv[2], sys.argv[3], 1e3 * statistics.median(changes),
      1e3 * statistics.median(secs), len(rows) / (sum(secs) + sum(ts))))
PY
    done
done
