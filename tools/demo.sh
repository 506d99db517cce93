#!/usr/bin/env bash
# The main job end to end on built-in data: synthesize stereo scenes with exact ground truth in
# SceneFlow, KITTI and Middlebury layouts, inspect and convert them, build occlusion masks (left-right
# check, and flipped inference through the bundled ONNX model), augment, validate, shard, evaluate,
# and prepare GOAT-ready datasets. Output goes to demo-out/ (override with GOAT_DEMO_OUT). Safe to rerun: finished
# scenes are kept.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${GOAT_DEMO_OUT:-demo-out}"

cargo build --release --quiet --bins
bin=target/release
ds="$out/dataset"

echo "== 1. synthesize 4 scenes (640x360, seed 7) into $ds/"
"$bin/goat-synth" --out "$ds" --count 4 --seed 7

echo
echo "== 2. inspect the exact SceneFlow-style PFM and the LiDAR-sparse KITTI-style PNG"
"$bin/goat-inspect" \
  "$ds/sceneflow/disparity/TRAIN/A/0000/left/0000.pfm" \
  "$ds/kitti/training/disp_occ_0/000000_10.png" \
  "$ds/middlebury/training/Synth0000/disp0GT.pfm"

echo
echo "== 3. convert PFM -> NPY, EXR and KITTI PNG, then read them back"
mkdir -p "$out/converted"
for ext in npy exr png; do
  "$bin/goat-inspect" --convert "$out/converted/0000.$ext" \
    "$ds/sceneflow/disparity/TRAIN/A/0000/left/0000.pfm" > /dev/null
done
"$bin/goat-inspect" "$out"/converted/0000.{npy,exr,png}

echo
echo "== 4. colour previews (KITTI devkit colour map, invalid = black)"
"$bin/goat-inspect" --colorize "$out/preview/{stem}.png" --color-max 96 \
  "$ds/sceneflow/disparity/TRAIN/A/0000/left/0000.pfm" \
  "$ds/kitti/training/disp_occ_0/000001_10.png" > /dev/null
ls -1 "$out/preview"

echo
echo "== 5. occlusion masks by left-right check (STTR/GOAT convention), GOAT file list"
"$bin/goat-occgen" lr "$ds" --out "$out/occlusion" --convention sttr --format npy,png,middlebury
head -n 2 "$out/occlusion/goat-occgen.list"

echo
echo "== 6. augmentation preview (GOAT chain, 3 variants per sample)"
"$bin/goat-augment" preview "$ds" --out "$out/augment-preview" --variants 3 --limit 3 --seed 7

echo
echo "== 7. manifest of the dataset, and validation (JUnit report for CI)"
"$bin/goat-manifest" scan "$ds" --out "$out/dataset.jsonl"
"$bin/goat-validate" "$ds" --manifest "$out/dataset.jsonl" --junit "$out/validate.xml" | tail -n 1

echo
echo "== 8. WebDataset shards (occlusion by the STTR rule), verified"
"$bin/goat-shards" write "$ds" --manifest "$out/dataset.jsonl" --out "$out/shards" --max-samples 4 --quiet
"$bin/goat-shards" verify "$out/shards"

echo
echo "== 9. evaluation: the exact dense disparity scored as a prediction on the KITTI-style ground truth"
mkdir -p "$out/pred"
for i in 0 1 2 3; do
  "$bin/goat-inspect" --convert "$out/pred/00000${i}_10.pfm" \
    "$ds/sceneflow/disparity/TRAIN/A/0000/left/000${i}.pfm" > /dev/null
done
"$bin/goat-eval" disp "$out/pred" "$ds/kitti/training/disp_occ_0" --benchmark kitti2015 \
  --region "$ds/kitti/training/disp_noc_0"

echo
echo "== 10. pseudo occlusion by flipped inference (bundled ONNX matcher) on the KITTI-style scenes,"
echo "       scored against the synthetic truth (which flipped inference never sees)"
bash tools/setup_ort.sh
"$bin/goat-occgen" flip "$ds/kitti" --out "$out/flip"
"$bin/goat-eval" occ "$out/flip/training/image_2/000000_10.occ.npy" \
  "$ds/middlebury/training/Synth0000/mask0nocc.png"

echo
echo "== 11. GOAT-ready datasets: the SceneFlow-layout scenes of step 1, and KITTI 2015, Middlebury 2014"
echo "       and Falling Things goat-synth trees (real file names), turned into the tree and lists GOAT's"
echo "       own loaders read"
src="$out/goat-sources"
"$bin/goat-synth" --out "$src" --count 4 --seed 7 --layout kitti2015,middlebury2014,fallingthings --quiet
"$bin/goat-occgen" goat sceneflow "$ds/sceneflow" --out "$out/goat" --quiet
"$bin/goat-occgen" goat kitti2015 "$src/kitti_2015" --out "$out/goat" --pseudo-gt --quiet
"$bin/goat-occgen" goat middlebury2014 "$src/middlebury2014" --out "$out/goat" --resolution h --quiet
"$bin/goat-occgen" goat falling-things "$src/fat" --out "$out/goat" --quiet
for list in SceneFlow_With_Occ.list kitti2015_occ_all.list middleburry2014_train_7col.list FAT_Trainlist_occ.txt; do
  echo "$list: $(wc -l < "$out/goat/$list") lines, first: $(head -n 1 "$out/goat/$list")"
done

echo "demo: done. Dataset in $ds/ (summary: $ds/goat-synth.json), masks in $out/occlusion/ and $out/flip/, preview $out/augment-preview/index.html, shards $out/shards/, GOAT datapath $out/goat/"
