#!/usr/bin/env bash
# A run under an MPI launcher bootstraps through MPI (src/app/cluster_bootstrap.h): no
# rendezvous file, no secret file, and the image equals the one-process render in every DSM mode.
# Usage: mpi_launch_test.sh FLAVOUR PROGRAM LAUNCHER [OTHER_PROGRAM OTHER_FLAVOUR]
#   FLAVOUR    "Open MPI" or "MPICH": the MPI PROGRAM is built with (its --version says so)
#   LAUNCHER   that MPI's launcher (mpirun.openmpi, mpiexec.mpich)
#   OTHER_*    a program built with the other MPI: started by LAUNCHER it must fail clearly
set -euo pipefail
flavour=$1 prog=$2 launcher=$3 other=${4:-} otherFlavour=${5:-}
work=$(mktemp -d /tmp/vmdsm-mpi-test.XXXXXX)
trap 'rm -rf "$work"' EXIT
cd "$work"
fail() { echo "FAIL: $*" >&2; exit 1; }

# Open MPI refuses root without these, and this 2-core machine needs oversubscription.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
# No secret or rendezvous may come from the environment: MPI must supply both.
unset VMDSM_SECRET_FILE VMDSM_SECRET_FD VMDSM_RANK VMDSM_SIZE VMDSM_COORDINATOR

"$prog" --version | grep -q "MPI bootstrap: $flavour" || fail "$prog --version does not name $flavour"
"$prog" gen rm --cube 64 -o vol.vmdsm --quiet
"$prog" render vol.vmdsm -o ref.png --width 160 --height 120 >ref.log 2>&1 || { cat ref.log; fail "one-process render"; }

for mode in "--dsm page --cache-bytes 64k" "--dsm object --access many --cache-bytes 128k" \
            "--dsm replicated"; do
  name=${mode%% --*}; name=${name#--dsm }
  # shellcheck disable=SC2086
  if ! timeout 120 "$launcher" -n 3 "$prog" render vol.vmdsm -o "mpi-$name.png" --width 160 --height 120 \
      $mode >"mpi-$name.log" 2>&1; then
    cat "mpi-$name.log"; fail "$name: the run under $launcher failed"
  fi
  grep -q "(rank 0 of 3)" "mpi-$name.log" || { cat "mpi-$name.log"; fail "$name: not a cluster of 3"; }
  cmp -s ref.png "mpi-$name.png" || fail "$name: the image differs from the one-process render"
  echo "ok: $flavour, $name DSM, 3 ranks: image identical to one process"
done
# Nothing was written beside the images and logs: no rendezvous file, no secret file.
extra=$(ls -A | grep -vE '^(vol\.vmdsm|ref\.(png|log)|mpi-[a-z]+\.(png|log))$' || true)
[[ -z $extra ]] || fail "files left behind: $extra"

# A rank that cannot listen: every rank ends with the reason, none waits for the others.
if timeout 60 "$launcher" -n 2 "$prog" render vol.vmdsm -o bad.png --listen 192.0.2.1 \
    >listen.log 2>&1; then
  fail "a run whose ranks cannot listen succeeded"
fi
grep -q "could not listen on 192.0.2.1" listen.log || { cat listen.log; fail "no clear listen error"; }
echo "ok: a rank that cannot listen is named, exit non-zero"

# A program built with the other MPI, started by this launcher, says so instead of hanging.
if [[ -n $other ]]; then
  if timeout 60 "$launcher" -n 2 "$other" render vol.vmdsm -o other.png >other.log 2>&1; then
    fail "$otherFlavour's program under $launcher succeeded"
  fi
  grep -q "built with $otherFlavour" other.log || { cat other.log; fail "no clear mismatch error"; }
  echo "ok: the $otherFlavour program under $launcher is refused with the reason"
fi
