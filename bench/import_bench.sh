#!/usr/bin/env bash
# Import throughput of every library-decoded importer (and NRRD raw as the plain-stream
# baseline) beside a plain copy of the same bytes, measured in the same run (docs/bricking.md,
# "Import throughput per format"). For each format in turn it writes one procedural uint16 volume
# of --size-mib MiB (default 1024: 1024 x 1024 x 512; bench/gen_import_inputs, uncompressed, the
# same voxels in every format) into a temporary directory under --dir, then, --runs times
# (default 3), each step after writing back dirty pages and, when it may (root), dropping the page
# cache, so every step reads a cold input:
#   read:   cat INPUT... > /dev/null                    (the input's bytes, read only)
#   copy:   cat INPUT... > COPY && sync                 (read and written back, as brick does)
#   brick:  vmdsm brick INPUT -o OUT.vmdsm --quiet && sync
# It removes the copy and the output after each step and the input before the next format, so
# the disk under --dir needs about 2.1 x --size-mib free at any time (input + output). Prints a
# Markdown table of medians (MB/s of input bytes) and brick/copy ratios; everything it created
# is removed on exit, also on Ctrl-C.
#
# Usage: bench/import_bench.sh [--size-mib N (or --size N)] [--runs N] [--dir DIR]
#                              [--formats "nrrd tiff vti hdf5 dicom"] [--vmdsm PATH] [--gen PATH]
#                              [--memory SIZE] [--threads N] [--no-drop-caches]
# A quick sanity run (not for figures): bench/import_bench.sh --size-mib 16 --runs 1
set -euo pipefail

size_mib=1024
runs=3
dir=${TMPDIR:-/var/tmp}
formats="nrrd tiff vti hdf5 dicom"
vmdsm=
gen=
memory=1G
threads=
drop=auto
while [ $# -gt 0 ]; do
    case "$1" in
        --size-mib|--size) size_mib=$2; shift 2 ;;
        --runs) runs=$2; shift 2 ;;
        --dir) dir=$2; shift 2 ;;
        --formats) formats=$2; shift 2 ;;
        --vmdsm) vmdsm=$2; shift 2 ;;
        --gen) gen=$2; shift 2 ;;
        --memory) memory=$2; shift 2 ;;
        --threads) threads=$2; shift 2 ;;
        --no-drop-caches) drop=no; shift ;;
        -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
        *) echo "import_bench: unknown option $1" >&2; exit 2 ;;
    esac
done

root=$(cd "$(dirname "$0")/.." && pwd)
find_bin() {  # name: the first build that has it
    for c in "$root/build/release/$1" "$root"/build/*/"$1"; do
        if [ -x "$c" ]; then echo "$c"; return; fi
    done
}
[ -n "$vmdsm" ] || vmdsm=$(find_bin vmdsm)
[ -n "$gen" ] || gen=$(find_bin bench/gen_import_inputs)
[ -x "${vmdsm:-}" ] || { echo "import_bench: no vmdsm binary; build it or pass --vmdsm" >&2; exit 2; }
[ -x "${gen:-}" ] || { echo "import_bench: no gen_import_inputs; build the target or pass --gen" >&2; exit 2; }
[ -x /usr/bin/time ] || { echo "import_bench: /usr/bin/time is needed (apt-get install time)" >&2; exit 2; }
if [ "$drop" = auto ]; then
    if [ -w /proc/sys/vm/drop_caches ]; then drop=yes; else drop=no; fi
fi

X=1024 Y=1024 Z=$((size_mib / 2))  # uint16: 2 MiB per z-plane
[ "$Z" -ge 1 ] || Z=1
need_kib=$((X * Y * Z * 2 * 21 / 10 / 1024))
free_kib=$(df -Pk "$dir" | awk 'NR == 2 {print $4}')
if [ "$free_kib" -lt "$need_kib" ]; then
    echo "import_bench: $dir has $((free_kib / 1024)) MiB free, the run needs about $((need_kib / 1024)) MiB; pass --dir" >&2
    exit 2
fi
work=$(mktemp -d "$dir/vmdsm-import-bench.XXXXXX")
trap 'rm -rf "$work"' EXIT
trap 'exit 130' INT TERM
echo "# import_bench: $X x $Y x $Z uint16 ($((X * Y * Z * 2 / 1048576)) MiB of voxels) per format, $runs runs, in $work" >&2

cold() {
    sync
    if [ "$drop" = yes ]; then echo 3 > /proc/sys/vm/drop_caches; fi
}
now() { date +%s.%N; }
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
mbps() { printf "%.1f" "$(echo "$1 / 1000000 / $2" | bc -l)"; }

extra=()
[ -n "$threads" ] && extra+=(--threads "$threads")
rows=()
for f in $formats; do
    case "$f" in
        nrrd) in="$work/in.nrrd" ;;
        tiff) in="$work/in.tif" ;;
        vti) in="$work/in.vti" ;;
        hdf5) in="$work/in.h5" ;;
        dicom) in="$work/in.dicom" ;;
        *) echo "import_bench: unknown format $f" >&2; exit 2 ;;
    esac
    echo "# $f: writing $in ..." >&2
    bytes=$("$gen" --format "$f" --dims $X $Y $Z --out "$in")
    if [ -d "$in" ]; then files=("$in"/*); else files=("$in"); fi
    sync
    read_s=() copy_s=() brick_s=() rss_kib=() brick_cpu=()
    for i in $(seq 1 "$runs"); do
        cold
        t0=$(now)
        cat "${files[@]}" > /dev/null
        t1=$(now)
        read_s+=("$(echo "$t1 - $t0" | bc -l)")

        cold
        t0=$(now)
        cat "${files[@]}" > "$work/copy"
        sync
        t1=$(now)
        rm -f "$work/copy"
        copy_s+=("$(echo "$t1 - $t0" | bc -l)")

        cold
        t0=$(now)
        /usr/bin/time -v -o "$work/time.txt" "$vmdsm" brick "$in" -o "$work/out.vmdsm" \
            --memory "$memory" --quiet "${extra[@]}"
        sync
        t1=$(now)
        rm -f "$work/out.vmdsm"
        brick_s+=("$(echo "$t1 - $t0" | bc -l)")
        rss_kib+=("$(awk -F': ' '/Maximum resident set size/ {print $2}' "$work/time.txt")")
        brick_cpu+=("$(awk -F': ' '/User time/ {u = $2} /System time/ {s = $2} END {print u + s}' "$work/time.txt")")
        echo "# $f run $i: read ${read_s[-1]} s, copy ${copy_s[-1]} s, brick ${brick_s[-1]} s (cpu ${brick_cpu[-1]} s, peak RSS ${rss_kib[-1]} KiB)" >&2
    done
    rm -rf "$in"
    mr=$(median "${read_s[@]}") mc=$(median "${copy_s[@]}") mb=$(median "${brick_s[@]}")
    rows+=("| $f | $bytes | ${#files[@]} | $(mbps "$bytes" "$mr") | $(mbps "$bytes" "$mc") | $(mbps "$bytes" "$mb") | $(printf "%.2f" "$(echo "$mc / $mb" | bc -l)") | $(median "${brick_cpu[@]}") | $(( $(printf '%s\n' "${rss_kib[@]}" | sort -n | tail -1) / 1024 )) |")
done

echo
echo "| format | input bytes | files | read (\`cat > /dev/null\`) MB/s | copy (\`cat > file\` + \`sync\`) MB/s | \`vmdsm brick\` (+ \`sync\`) MB/s | brick / copy | brick CPU user+sys (s) | brick peak RSS (MiB) |"
echo "|---|---|---|---|---|---|---|---|---|"
printf '%s\n' "${rows[@]}"
echo
echo "medians of $runs runs; MB/s = input bytes / wall time; page cache dropped before each step: $drop; --memory $memory"
echo "machine: $(nproc) cores, load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"
