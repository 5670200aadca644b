#!/usr/bin/env bash
# The viewer's real-browser test (CTest: viewer_browser, label "browser").
# Usage: run.sh VMDSM VIEWER_TEST_VOLUME WORKDIR
# Installs playwright-core from the npm registry into WORKDIR (npm ci against package-lock.json;
# only when the lock changed), generates a small dataset and runs viewer.test.mjs against the
# system's Chromium. Exits 77 (CTest: skipped) with the reason when Chromium, node or npm is
# missing. Set VMDSM_VIEWER_SCREENSHOT=path.png to also save a screenshot of the page, and
# VMDSM_VIEWER_DATASET=file.vmdsm to drive another dataset than the generated one.
# VMDSM_VIEWER_ARGS="--nodes 3 --dsm page" runs the viewer over a cluster (VMDSM_VIEWER_NODE: a
# node name the statistics table must show, e.g. "rank 1").
set -euo pipefail
skip() { echo "SKIP: $*"; exit 77; }
chromium=${VMDSM_CHROMIUM:-/usr/bin/chromium}
[[ -x $chromium ]] || skip "no Chromium at $chromium (Debian package chromium; bash scripts/setup.sh installs it)"
command -v node >/dev/null || skip "node is not installed (Debian package nodejs)"
command -v npm >/dev/null || skip "npm is not installed (Debian package npm)"
major=$(node -p 'process.versions.node.split(".")[0]')
((major >= 18)) || skip "node $major is too old for playwright-core (needs 18 or newer)"
vmdsm=$(realpath "$1") tool=$(realpath "$2") work=$(realpath -m "$3")

here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$work"
cp "$here/package.json" "$here/package-lock.json" "$here/viewer.test.mjs" "$work/"
cd "$work"
if ! cmp -s package-lock.json .installed-lock.json || [[ ! -d node_modules/playwright-core ]]; then
  echo "installing playwright-core from the npm registry (npm ci)"
  npm ci --no-audit --no-fund --loglevel=error
  cp package-lock.json .installed-lock.json
fi
dataset=${VMDSM_VIEWER_DATASET:-}
if [[ -z $dataset ]]; then
  dataset=$work/volume.vmdsm
  "$tool" "$dataset" 64 >/dev/null
fi
shot=()
[[ -n ${VMDSM_VIEWER_SCREENSHOT:-} ]] && shot=(--screenshot "$VMDSM_VIEWER_SCREENSHOT")
[[ -n ${VMDSM_VIEWER_ARGS:-} ]] && shot+=(--view-args "$VMDSM_VIEWER_ARGS")
[[ -n ${VMDSM_VIEWER_NODE:-} ]] && shot+=(--expect-node "$VMDSM_VIEWER_NODE")
exec node viewer.test.mjs --vmdsm "$vmdsm" --dataset "$dataset" --chromium "$chromium" \
  --sample "$here/../data/recorded_session.json" "${shot[@]}"
