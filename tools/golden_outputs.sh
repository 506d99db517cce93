#!/usr/bin/env bash
# Runs every goat-* tool on built-in data (goat-synth, all layouts) and on named real samples of
# the shared data, then prints the SHA-256 of every file written and of every tool's stdout.
# tests/it/golden.rs compares the list with tests/golden/outputs.sha256, recorded at the commit a
# refactoring started from (docs/architecture.md): a move changes no output byte.
#
# Usage: tools/golden_outputs.sh BIN_DIR WORK_DIR SHARED_DATA
#   BIN_DIR      directory holding the goat-* binaries
#   WORK_DIR     an empty directory (outputs go there; paths in them are relative to it)
#   SHARED_DATA  the shared real samples (../shared/data)
# flip runs when ONNX Runtime is found (ORT_DYLIB_PATH); its outputs are listed apart.
set -euo pipefail
# Physical paths (pwd -P): outputs hold resolved paths (link targets, the model's file).
repo="$(cd "$(dirname "$0")/.." && pwd -P)"
bin="$(cd "$1" && pwd -P)"
work="$2"
shared="$(cd "$3" && pwd -P)"
cd "$work"
work="$(pwd -P)"

run() { # name, command...: stdout and the exit status kept as stdout/NAME.txt
  local name="$1" status=0
  shift
  mkdir -p stdout
  "$@" >"stdout/$name.txt" || status=$?
  echo "exit status $status" >>"stdout/$name.txt"
}

# Named real samples, copied so that the trees and every path in an output are the same anywhere.
mkdir -p real
cp -r "$shared/middlebury2014/Motorcycle-Q" real/mb2014
mkdir -p real/middeval3/trainingQ
cp -r "$shared/middeval3/trainingQ/Teddy" real/middeval3/trainingQ/
cp -r "$shared/kitti2015/000046_10" real/kitti
cp -r "$shared/sceneflow/A-0032-0006" real/sceneflow
cp -r "$shared/eth3d/playground" real/eth3d

run synth "$bin/goat-synth" --out ds --count 2 --seed 7 --quiet
run synth-all "$bin/goat-synth" --out all --count 2 --seed 7 --layout all --quiet

run inspect "$bin/goat-inspect" ds/sceneflow/disparity/TRAIN/A/0000/left/0000.pfm \
  ds/kitti/training/disp_occ_0/000000_10.png ds/middlebury/training/Synth0000/disp0GT.pfm \
  real/mb2014/disp0GT.pfm real/kitti/disp_occ_0/000046_10.png real/eth3d/disp0.pfm
mkdir -p converted
for ext in npy exr png; do
  run "convert-$ext" "$bin/goat-inspect" --convert "converted/0000.$ext" \
    ds/sceneflow/disparity/TRAIN/A/0000/left/0000.pfm
done
run colorize "$bin/goat-inspect" --colorize "preview/{stem}.png" --color-max 96 \
  ds/sceneflow/disparity/TRAIN/A/0000/left/0000.pfm real/kitti/disp_occ_0/000046_10.png

run lr "$bin/goat-occgen" lr ds --out occ --convention sttr --format npy,png,middlebury --quiet
run lr-mb "$bin/goat-occgen" lr real/mb2014 --out occ-mb --convention middlebury \
  --format npy,png,middlebury --quiet
run left-only "$bin/goat-occgen" left-only real/middeval3 --out left-only --quiet

run preview "$bin/goat-augment" preview ds --out augment-preview --variants 2 --limit 2 --seed 7

for layout in all/*/; do
  name="$(basename "$layout")"
  run "scan-$name" "$bin/goat-manifest" scan "$layout" --out "manifests/$name.jsonl"
  run "validate-$name" "$bin/goat-validate" "$layout" --manifest "manifests/$name.jsonl" \
    --junit "validate/$name.xml" --json
done
for tree in mb2014 middeval3 kitti eth3d sceneflow; do
  run "scan-real-$tree" "$bin/goat-manifest" scan "real/$tree" --out "manifests/real-$tree.jsonl"
  run "validate-real-$tree" "$bin/goat-validate" "real/$tree" --json
done

run shards "$bin/goat-shards" write ds --out shards --max-samples 3 --quiet --seed 3
run shards-gz "$bin/goat-shards" write ds --out shards-gz --max-samples 3 --gzip --hash sha256 --quiet
run shards-parquet "$bin/goat-shards" write ds --out shards-parquet --format parquet --max-samples 3 --quiet
run shards-verify "$bin/goat-shards" verify shards

mkdir -p pred
for i in 0 1; do
  "$bin/goat-inspect" --convert "pred/00000${i}_10.pfm" \
    "ds/sceneflow/disparity/TRAIN/A/0000/left/000${i}.pfm" >/dev/null
done
run eval-kitti "$bin/goat-eval" disp pred ds/kitti/training/disp_occ_0 --benchmark kitti2015 \
  --region ds/kitti/training/disp_noc_0 --format json
run eval-occ "$bin/goat-eval" occ occ-mb/occ0.nocc.png real/mb2014/mask0nocc.png --format json

run goat-kitti "$bin/goat-occgen" goat kitti2015 all/kitti_2015 --out goat --quiet
run goat-mb "$bin/goat-occgen" goat middlebury2014 all/middlebury2014 --out goat --resolution h --quiet
run goat-fat "$bin/goat-occgen" goat falling-things all/fat --out goat --quiet
run goat-sceneflow "$bin/goat-occgen" goat sceneflow all/sceneflow --out goat/sf --quiet

if [ -n "${ORT_DYLIB_PATH:-}" ]; then
  run flip "$bin/goat-occgen" flip ds/kitti --out flip --quiet
fi

# Every file, sorted by path; links by their target. Text is normalised first: the work
# directory, the repository and the ONNX Runtime library are placeholders, and the lines that
# depend on where a run happened (parameter hashes include the root's absolute path) or on its
# timing are left out. The bookkeeping directories (.goat-*/: journals, claims, whose line order
# follows thread scheduling) are not outputs.
normalise() {
  sed -e "s#$work#WORK#g" -e "s#$repo#REPO#g" -e "s#${ORT_DYLIB_PATH:-/nonexistent}#ORT#g" \
    -e '/"params_hash"/d' -e '/ s per frame/d' "$1"
}
find . -type l -printf '%p -> %l\n' | LC_ALL=C sort >links.txt
find . -path '*/.goat-*' -prune -o -type f -print0 | LC_ALL=C sort -z |
  while IFS= read -r -d '' f; do
    case "$f" in
    *.json | *.jsonl | *.txt | *.list | *.xml | *.html | *.csv | *.md)
      echo "$(normalise "$f" | sha256sum | cut -d' ' -f1)  $f"
      ;;
    *) sha256sum "$f" ;;
    esac
  done
