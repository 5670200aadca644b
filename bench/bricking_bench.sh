#!/usr/bin/env bash
# Bricking throughput beside a plain copy of the same file, measured in the same run. Creates a raw uint8 input of --size-gib GiB (default 2; random bytes, so nothing is
# compressible and every brick differs) in a temporary directory under --dir, then alternates
#   copy:  cp INPUT COPY && sync               (coreutils cp: copy_file_range, in the kernel)
#   cat:   cat INPUT > COPY && sync            (read/write through user space)
#   brick: vmdsm brick INPUT -o OUT.vmdsm --dims X Y Z --type uint8 --quiet && sync
# --runs times (default 3). Before every timed step it writes back dirty pages and, when it may
# (root), drops the page cache (echo 3 > /proc/sys/vm/drop_caches), so every step reads a cold
# input and ends with its output on disk (vmdsm fsyncs itself; the trailing sync is for the copies).
# Peak resident memory of each brick run comes from /usr/bin/time -v. Prints a Markdown table
# with medians and the ratio brick/copy; everything it created is removed on exit.
#
# Usage: bench/bricking_bench.sh [--size-gib N] [--runs N] [--dir DIR] [--vmdsm PATH]
#                                [--threads N] [--memory SIZE] [--no-drop-caches]
set -euo pipefail

size_gib=2
runs=3
dir=${TMPDIR:-/tmp}
vmdsm=
threads=
memory=1G
drop=auto
while [ $# -gt 0 ]; do
    case "$1" in
        --size-gib) size_gib=$2; shift 2 ;;
        --runs) runs=$2; shift 2 ;;
        --dir) dir=$2; shift 2 ;;
        --vmdsm) vmdsm=$2; shift 2 ;;
        --threads) threads=$2; shift 2 ;;
        --memory) memory=$2; shift 2 ;;
        --no-drop-caches) drop=no; shift ;;
        -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
        *) echo "bricking_bench: unknown option $1" >&2; exit 2 ;;
    esac
done

root=$(cd "$(dirname "$0")/.." && pwd)
if [ -z "$vmdsm" ]; then
    for c in "$root/build/release/vmdsm" "$root"/build/*/vmdsm; do
        if [ -x "$c" ]; then vmdsm=$c; break; fi
    done
fi
[ -x "${vmdsm:-}" ] || { echo "bricking_bench: no vmdsm binary; build it or pass --vmdsm" >&2; exit 2; }
[ -x /usr/bin/time ] || { echo "bricking_bench: /usr/bin/time is needed (apt-get install time)" >&2; exit 2; }

if [ "$drop" = auto ]; then
    if [ -w /proc/sys/vm/drop_caches ]; then drop=yes; else drop=no; fi
fi
work=$(mktemp -d "$dir/vmdsm-bricking-bench.XXXXXX")
trap 'rm -rf "$work"' EXIT

X=1024 Y=1024 Z=$((size_gib * 1024))  # uint8: 1 MiB per z-plane
bytes=$((X * Y * Z))
echo "# bricking_bench: $size_gib GiB input ($X x $Y x $Z uint8), $runs runs, in $work" >&2
echo "# creating the input from /dev/urandom ..." >&2
head -c "$bytes" /dev/urandom > "$work/in.raw"
sync

cold() {
    sync
    if [ "$drop" = yes ]; then echo 3 > /proc/sys/vm/drop_caches; fi
}
now() { date +%s.%N; }

extra=()
[ -n "$threads" ] && extra+=(--threads "$threads")
copy_s=() cat_s=() brick_s=() rss_kib=() copy_cpu=() cat_cpu=() brick_cpu=()
for i in $(seq 1 "$runs"); do
    cold
    t0=$(now)
    /usr/bin/time -f "%U %S" -o "$work/cptime.txt" cp "$work/in.raw" "$work/copy.raw"
    sync
    t1=$(now)
    rm -f "$work/copy.raw"
    copy_s+=("$(echo "$t1 - $t0" | bc -l)")
    copy_cpu+=("$(awk '{print $1 + $2}' "$work/cptime.txt")")

    cold
    t0=$(now)
    /usr/bin/time -f "%U %S" -o "$work/cattime.txt" sh -c 'cat "$1" > "$2"' cat "$work/in.raw" "$work/copy.raw"
    sync
    t1=$(now)
    rm -f "$work/copy.raw"
    cat_s+=("$(echo "$t1 - $t0" | bc -l)")
    cat_cpu+=("$(awk '{print $1 + $2}' "$work/cattime.txt")")

    cold
    t0=$(now)
    /usr/bin/time -v -o "$work/time.txt" "$vmdsm" brick "$work/in.raw" -o "$work/out.vmdsm" \
        --dims $X $Y $Z --type uint8 --memory "$memory" --quiet "${extra[@]}"
    sync
    t1=$(now)
    brick_s+=("$(echo "$t1 - $t0" | bc -l)")
    rss_kib+=("$(awk -F': ' '/Maximum resident set size/ {print $2}' "$work/time.txt")")
    brick_cpu+=("$(awk -F': ' '/User time/ {u = $2} /System time/ {s = $2} END {print u + s}' "$work/time.txt")")
    out_bytes=$(stat -c %s "$work/out.vmdsm")
    rm -f "$work/out.vmdsm"
    echo "# run $i: cp ${copy_s[-1]} s (cpu ${copy_cpu[-1]} s), cat ${cat_s[-1]} s (cpu ${cat_cpu[-1]} s), brick ${brick_s[-1]} s (cpu ${brick_cpu[-1]} s), brick peak RSS ${rss_kib[-1]} KiB" >&2
done

median() { printf '%s\n' "$@" | sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
mc=$(median "${copy_s[@]}")
mt=$(median "${cat_s[@]}")
mb=$(median "${brick_s[@]}")
best=$(printf '%s\n' "$mc" "$mt" | sort -g | head -1)
max_rss=$(printf '%s\n' "${rss_kib[@]}" | sort -n | tail -1)
mbps() { echo "scale=1; $bytes / 1000000 / $1" | bc -l; }

echo
r2() { for v in "$@"; do printf '%.2f ' "$v"; done; }
echo "| step | wall time of each run (s) | median (s) | MB/s (input bytes / median) | CPU user+sys, median (s) |"
echo "|---|---|---|---|---|"
echo "| plain copy (\`cp\` + \`sync\`) | $(r2 "${copy_s[@]}")| $(r2 "$mc")| $(mbps "$mc") | $(median "${copy_cpu[@]}") |"
echo "| plain copy (\`cat > file\` + \`sync\`) | $(r2 "${cat_s[@]}")| $(r2 "$mt")| $(mbps "$mt") | $(median "${cat_cpu[@]}") |"
echo "| \`vmdsm brick\` (+ \`sync\`) | $(r2 "${brick_s[@]}")| $(r2 "$mb")| $(mbps "$mb") | $(median "${brick_cpu[@]}") |"
echo
echo "brick / copy throughput ratio: $(echo "scale=2; $mc / $mb" | bc -l) against cp, $(echo "scale=2; $mt / $mb" | bc -l) against cat, $(echo "scale=2; $best / $mb" | bc -l) against the faster of the two"
echo "input $bytes bytes, bricked output $out_bytes bytes; page cache dropped before each step: $drop"
echo "vmdsm brick peak RSS (max of runs): $max_rss KiB = $(echo "scale=1; $max_rss / 1024" | bc -l) MiB; --memory $memory"
echo "machine: $(nproc) cores, load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"
