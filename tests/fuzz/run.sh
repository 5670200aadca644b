#!/usr/bin/env bash
# Runs the libFuzzer harnesses of a VMDSM_FUZZ build on copies of their seed corpora.
#
#   tests/fuzz/run.sh BUILD_DIR SECONDS_PER_HARNESS [HARNESS...]
#
# BUILD_DIR holds tests/fuzz/fuzz_<harness> (cmake ... -DVMDSM_FUZZ=ON, target `fuzzers`).
# Each harness (all of them unless some are named: net_frame, import_nrrd, ...) runs for
# SECONDS_PER_HARNESS seconds of fuzzing (-max_total_time; 0: each seed input once, a replay)
# under ASan+UBSan with leak detection, in a scratch directory of its own: the repository is
# never written, and new inputs found stay in the scratch copy. Any crash, leak, timeout
# (-timeout, per input) or memory blow-up (-rss_limit_mb) fails the run; the input that caused
# it is copied to $FUZZ_ARTIFACTS (default /tmp/vmdsm-fuzz-artifacts) and the end of the log is
# printed. One table line per harness: executions, executions per second, and the coverage
# libFuzzer reports at the end (cov: edges, ft: features, corp: corpus entries).
# Environment: FUZZ_RUNS (stop after this many executions, or at SECONDS_PER_HARNESS if that
# comes first: the long runs of docs/reliability.md), FUZZ_TIMEOUT (s per input, default 10),
# FUZZ_RSS_MB (default 2048), FUZZ_ARTIFACTS, FUZZ_KEEP=1 (keep the scratch directories).
# Stopped (Ctrl-C, SIGTERM, SIGHUP), it stops the running harness and removes its scratch
# directory: a stopped run leaves nothing in /dev/shm.
set -euo pipefail
if [[ $# -lt 2 ]]; then
    echo "usage: $0 BUILD_DIR SECONDS_PER_HARNESS [HARNESS...]" >&2
    exit 2
fi
build=$1
seconds=$2
shift 2
here=$(cd "$(dirname "$0")" && pwd)
if [[ $# -gt 0 ]]; then
    harnesses=("$@")
else
    harnesses=()
    for d in "$here"/corpus/*/; do harnesses+=("$(basename "$d")"); done
fi
artifacts=${FUZZ_ARTIFACTS:-/tmp/vmdsm-fuzz-artifacts}
scratch_root=$( [[ -d /dev/shm && -w /dev/shm ]] && echo /dev/shm || echo "${TMPDIR:-/tmp}")
export ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=1:handle_abort=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export LSAN_OPTIONS=suppressions=$here/lsan.supp  # leaks inside system libraries (see there)

# The running harness and its scratch directory, stopped and removed however the script ends.
work=
child=
cleanup() {
    if [[ -n $child ]]; then
        kill "$child" 2>/dev/null || true
        wait "$child" 2>/dev/null || true
    fi
    [[ -z $work || ${FUZZ_KEEP:-0} == 1 ]] || rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
trap 'exit 129' HUP

failed=0
printf '%-18s %12s %9s %7s %7s %6s  %s\n' harness executions exec/s cov ft corp result
for h in "${harnesses[@]}"; do
    bin="$build/tests/fuzz/fuzz_$h"
    if [[ ! -x $bin ]]; then
        printf '%-18s %s\n' "$h" "missing: $bin (build the target fuzz_$h)"
        failed=1
        continue
    fi
    # Not named vmdsm*: the Ctrl-C tests look for shared memory of that name left by a run.
    work=$(mktemp -d "$scratch_root/fuzz-$h.XXXXXX")
    mkdir -p "$work/corpus" "$work/artifacts" "$work/tmp"
    cp -r "$here/corpus/$h/." "$work/corpus/"
    # libhdf5 asks for blocks of the sizes a corrupt file claims (4 GiB for one object header)
    # and never touches them when the read they are for is refused: a finding for libFuzzer's
    # malloc limit (the RSS limit by default), nothing for the process. The RSS limit still holds.
    malloc_mb=${FUZZ_RSS_MB:-2048}
    [[ $h != import_hdf5 ]] || malloc_mb=8192
    args=(-timeout="${FUZZ_TIMEOUT:-10}" -rss_limit_mb="${FUZZ_RSS_MB:-2048}"
          -malloc_limit_mb="$malloc_mb"
          -artifact_prefix="$work/artifacts/" -print_final_stats=1)
    [[ -z ${FUZZ_RUNS:-} ]] || args+=(-runs="$FUZZ_RUNS")
    if [[ $seconds -gt 0 ]]; then
        args+=(-max_total_time="$seconds" "$work/corpus")
    else
        args+=(-runs=0 "$work/corpus")  # replay: run every seed once
    fi
    status=0
    # In the background so that a signal to this script is handled at once (a foreground
    # child would delay the trap until it ended).
    TMPDIR="$work/tmp" "$bin" "${args[@]}" </dev/null >"$work/log" 2>&1 &
    child=$!
    wait "$child" || status=$?
    child=
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$work/log" | tail -1)
    rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$work/log" | tail -1)
    last=$(grep -E '^#[0-9]+.*cov: ' "$work/log" | tail -1 || true)
    cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
    ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
    corp=$(sed -n 's/.* corp: \([0-9]*\).*/\1/p' <<<"$last")
    result=ok
    if [[ $status -ne 0 ]]; then
        result="FAILED (exit $status)"
        failed=1
    fi
    printf '%-18s %12s %9s %7s %7s %6s  %s\n' "$h" "${execs:-?}" "${rate:-?}" "${cov:-?}" \
        "${ft:-?}" "${corp:-?}" "$result"
    if [[ $status -ne 0 ]]; then
        mkdir -p "$artifacts/$h"
        cp -r "$work/artifacts/." "$artifacts/$h/" 2>/dev/null || true
        cp "$work/log" "$artifacts/$h/log"
        echo "---- $h: the end of its log (inputs and log in $artifacts/$h) ----"
        grep -v -E '^#[0-9]|NEW_FUNC' "$work/log" | tail -40
        echo "----"
    fi
    [[ ${FUZZ_KEEP:-0} == 1 ]] || rm -rf "$work"
    work=
done
exit $failed
