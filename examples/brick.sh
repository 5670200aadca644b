#!/usr/bin/env bash
# Bricks the five shared data sets (../shared/datasets, docs/design.md "Data") into OUT_DIR
# (default: this folder), where the scene and session files beside this script find them:
#
#   bash examples/brick.sh                      # then: vmdsm render examples/bonsai.json -o bonsai.png
#   bash examples/brick.sh /tmp/ex bonsai       # only some, elsewhere (then pass --dataset)
#
# VMDSM (default build/release/vmdsm) and DATASETS (default ../shared/datasets beside the source
# tree) override where the program and the data are. tests/app/examples_test.cpp runs this script.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(dirname "$here")
vmdsm=${VMDSM:-$root/build/release/vmdsm}
data=${DATASETS:-$root/../shared/datasets}
out=${1:-$here}
shift || true
names=("$@")
((${#names[@]})) || names=(bonsai headsq lidc_chest ironprot betagal)

mkdir -p "$out"
for name in "${names[@]}"; do
  case $name in
    bonsai) args=("$data/bonsai_ct_uint8/bonsai.nii.gz") ;;
    headsq) args=("$data/headsq_ct_int16/headsq_64x64x93_int16_le.raw.gz"
                  --dims 64 64 93 --type int16 --spacing 3.2 3.2 1.5) ;;
    lidc_chest) args=("$data/lidc_chest_ct_uint8/lidc2_256x256x133_uint8.raw.gz"
                      --dims 256 256 133 --type uint8 --spacing 1.40625 1.40625 2.5) ;;
    ironprot) args=("$data/ironprot_uint8/ironProt.vtk") ;;
    betagal) args=("$data/betagal_cryoem_float32/betaGal.mrc") ;;
    *) echo "brick.sh: unknown data set '$name' (known: bonsai headsq lidc_chest ironprot betagal)" >&2
       exit 2 ;;
  esac
  "$vmdsm" brick "${args[@]}" -o "$out/$name.vmdsm" --quiet
  echo "brick.sh: $out/$name.vmdsm"
done
