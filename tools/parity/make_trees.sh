#!/usr/bin/env bash
# Build /work/parity/trees/<name>/ : roots that torchvision's stereo dataset classes read.
# Everything is a symlink into goat-synth output (/work/parity/synth*) or /work/shared/data,
# except one generated stand-in mask for the real ETH3D scene (see below).
# Rerunnable: removes and rebuilds trees/ and demos/.
#
#   PARITY_DIR=/tmp/parity SHARED_DATA=../shared/data GOAT_SYNTH=target/release/goat-synth \
#   PYTHON=/path/to/venv-with-torchvision/bin/python tools/parity/make_trees.sh
set -euo pipefail
P=${PARITY_DIR:-/work/parity}
S=$P/synth
D=${SHARED_DATA:-/work/shared/data}
SYNTH=${GOAT_SYNTH:-target/release/goat-synth}
PY=${PYTHON:-python3}
# goat-synth output: seed 0 for every layout; seeds 1-4 fill CREStereo's other folders and
# Falling Things' `single/` variant (torchvision requires them all).
for seed in 0 1 2 3 4; do
  out=$S; [ "$seed" -gt 0 ] && out=$P/synth-seed$seed
  "$SYNTH" --out "$out" --layout all --count 3 --width 160 --height 96 --max-disparity 48 \
    --seed "$seed" --quiet
done
T=$P/trees
rm -rf "$T" "$P/demos"
mkdir -p "$T" "$P/demos" "$P/generated"

ln_dir() { mkdir -p "$(dirname "$2")"; ln -s "$1" "$2"; }
# link every file of dir $1 into new dir $2
ln_files() { mkdir -p "$2"; for f in "$1"/*; do ln -s "$f" "$2/$(basename "$f")"; done; }

# ---------------- synthetic trees (goat-synth seed 0, 160x96, 3 scenes) ----------------
# CarlaStereo: carla-highres/trainingF/<scene>/{im0,im1}.png, disp{0,1}GT.pfm
ln_dir "$S/middlebury/training" "$T/carla/carla-highres/trainingF"

# Kitti2012Stereo: Kitti2012/training/{colored_0,colored_1}/*_10.png, disp_noc/*.png
ln_dir "$S/kitti_2012" "$T/kitti2012/Kitti2012"

# Kitti2015Stereo: Kitti2015/training/{image_2,image_3,disp_occ_0,disp_occ_1}/*.png
K=$T/kitti2015/Kitti2015/training
for d in image_2 image_3 disp_occ_0 disp_noc_0; do ln_dir "$S/kitti_2015/training/$d" "$K/$d"; done
# goat-synth writes no disp_occ_1; torchvision requires the folder (it reads the file and
# discards it). Placeholder: disp_occ_1/X -> disp_occ_0/X.
ln_files "$S/kitti_2015/training/disp_occ_0" "$K/disp_occ_1"

# Middlebury2014Stereo: Middlebury2014/train/<scene>-perfect/{im0,im1}.png, disp{0,1}.pfm
# scene names must start with an official train-split name (torchvision lines 516-522).
M=$T/middlebury2014/Middlebury2014/train
ln_dir "$S/middlebury2014/Synth0000-perfect" "$M/Adirondack-perfect"
ln_dir "$S/middlebury2014/Synth0001-perfect" "$M/Jadeplant-perfect"
ln_dir "$S/middlebury2014/Synth0002-perfect" "$M/Motorcycle-perfect"

# CREStereo: CREStereo/{shapenet,reflective,tree,hole}/*_{left,right}.jpg, *_{left,right}.disp.png
# all four folders must be non-empty (torchvision raises otherwise): seeds 0..3
C=$T/crestereo/CREStereo
ln_dir "$S/crestereo/tree" "$C/tree"
ln_dir "$P/synth-seed1/crestereo/tree" "$C/shapenet"
ln_dir "$P/synth-seed2/crestereo/tree" "$C/reflective"
ln_dir "$P/synth-seed3/crestereo/tree" "$C/hole"

# FallingThingsStereo: FallingThings/single/<obj>/<scene>/ and FallingThings/mixed/<scene>/
F=$T/fallingthings/FallingThings
ln_dir "$S/fat/mixed" "$F/mixed"
ln_dir "$P/synth-seed4/fat/mixed/kitchen_0" "$F/single/002_master_chef_can_16k/kitchen_0"

# SceneFlowStereo: SceneFlow/{FlyingThings3D,Monkaa,Driving}/{frames_cleanpass,disparity}/...
ln_dir "$S/sceneflow" "$T/sceneflow/SceneFlow/FlyingThings3D"
ln_dir "$S/monkaa" "$T/sceneflow/SceneFlow/Monkaa"
ln_dir "$S/driving" "$T/sceneflow/SceneFlow/Driving"

# SintelStereo: Sintel/training/{final,clean}_{left,right}/<scene>/, disparities, occlusions, outofframe
ln_dir "$S/sintel" "$T/sintel/Sintel"

# InStereo2k: InStereo2k/train/<scene>/{left,right}.png, {left,right}_disp.png
# goat-synth (like the release) nests scenes under train/part1/; torchvision globs train/*/,
# so the part folder is flattened away here.
ln_dir "$S/instereo2k/train/part1" "$T/instereo2k/InStereo2k/train"

# ETH3DStereo: ETH3D/two_view_training/<scene>/im{0,1}.png, two_view_training_gt/<scene>/{disp0GT.pfm,mask0nocc.png}
ln_dir "$S/eth3d" "$T/eth3d/ETH3D"

# ---------------- real samples (/work/shared/data, symlinks only) ----------------
# KITTI 2015 frame 000046_10 (left GT only in the sample; disp_occ_1 placeholder as above)
R=$T/real-kitti2015/Kitti2015/training
for d in image_2 image_3 disp_occ_0; do ln_files "$D/kitti2015/000046_10/$d" "$R/$d"; done
ln_files "$D/kitti2015/000046_10/disp_occ_0" "$R/disp_occ_1"

# Middlebury 2014 Motorcycle-Q (MiddEval3 names disp{0,1}GT.pfm -> 2014 names disp{0,1}.pfm)
R=$T/real-middlebury2014/Middlebury2014/train/Motorcycle-perfect
mkdir -p "$R"
for f in im0.png im1.png calib.txt; do ln -s "$D/middlebury2014/Motorcycle-Q/$f" "$R/$f"; done
ln -s "$D/middlebury2014/Motorcycle-Q/disp0GT.pfm" "$R/disp0.pfm"
ln -s "$D/middlebury2014/Motorcycle-Q/disp1GT.pfm" "$R/disp1.pfm"

# MiddEval3 trainingQ Adirondack/Pipes/Teddy via Middlebury2014Stereo; left GT only:
# disp1.pfm is a placeholder -> disp0GT.pfm (read and discarded by torchvision)
for sc in Adirondack Pipes Teddy; do
  R=$T/real-middeval3q/Middlebury2014/train/$sc-perfect
  mkdir -p "$R"
  for f in im0.png im1.png calib.txt; do ln -s "$D/middeval3/trainingQ/$sc/$f" "$R/$f"; done
  ln -s "$D/middeval3/trainingQ/$sc/disp0GT.pfm" "$R/disp0.pfm"
  ln -s "$D/middeval3/trainingQ/$sc/disp0GT.pfm" "$R/disp1.pfm"
done

# CarlaStereo reads exactly MiddEval3 names: Motorcycle-Q as a Carla scene
ln_dir "$D/middlebury2014/Motorcycle-Q" "$T/real-carla/carla-highres/trainingF/Motorcycle-Q"

# ETH3D playground: the sample ships no mask0nocc.png, which torchvision requires.
# Stand-in (generated here, outside shared): 255 where disp0 is finite, 0 where +inf.
# torchvision only uses mask.astype(bool), so this equals what the official mask would give
# if its 0-pixels are exactly the +inf pixels (true of Middlebury's; unverified for ETH3D).
R=$T/real-eth3d/ETH3D
mkdir -p "$R/two_view_training/playground" "$R/two_view_training_gt/playground"
for f in im0.png im1.png calib.txt; do ln -s "$D/eth3d/playground/$f" "$R/two_view_training/playground/$f"; done
ln -s "$D/eth3d/playground/disp0.pfm" "$R/two_view_training_gt/playground/disp0GT.pfm"
"$PY" - "$D/eth3d/playground/disp0.pfm" "$P/generated/eth3d-playground-mask0nocc.png" <<'EOF'
import sys, numpy as np
from PIL import Image
from torchvision.datasets.utils import _read_pfm
d = _read_pfm(sys.argv[1], slice_channels=1)[0]
Image.fromarray(np.where(np.isfinite(d), 255, 0).astype(np.uint8)).save(sys.argv[2])
EOF
ln -s "$P/generated/eth3d-playground-mask0nocc.png" "$R/two_view_training_gt/playground/mask0nocc.png"

# SceneFlow FlyingThings3D frame A-0032-0006 (STTR names -> FlyingThings3D names TRAIN/A/0032/*/0006)
# and the FlyingThings3D-like dmb-demo-0 frame
R=$T/real-sceneflow/SceneFlow/FlyingThings3D
for v in left right; do
  mkdir -p "$R/frames_cleanpass/TRAIN/A/0032/$v" "$R/disparity/TRAIN/A/0032/$v" \
           "$R/frames_cleanpass/TRAIN/A/dmb-demo-0/$v" "$R/disparity/TRAIN/A/dmb-demo-0/$v"
  ln -s "$D/sceneflow/A-0032-0006/RGB_cleanpass/$v/A-0032-0006.png" "$R/frames_cleanpass/TRAIN/A/0032/$v/0006.png"
  ln -s "$D/sceneflow/A-0032-0006/disparity/$v/A-0032-0006.pfm" "$R/disparity/TRAIN/A/0032/$v/0006.pfm"
  ln -s "$D/sceneflow/dmb-demo-0/images/$v/0.png" "$R/frames_cleanpass/TRAIN/A/dmb-demo-0/$v/0000.png"
  ln -s "$D/sceneflow/dmb-demo-0/disparity/$v/0.pfm" "$R/disparity/TRAIN/A/dmb-demo-0/$v/0000.pfm"
done

# ---------------- demos of layout pitfalls (not dumped) ----------------
# KITTI 2015 as released: image_2/ holds *_10.png AND *_11.png, disp_occ_0/ only *_10.png
R=$P/demos/kitti2015-multiframe/Kitti2015/training
mkdir -p "$R/image_2" "$R/image_3"
for v in image_2 image_3; do
  for f in "$S/kitti_2015/training/$v"/*_10.png; do ln -s "$f" "$R/$v/$(basename "$f")"; done
  for f in "$P/synth-seed5/kitti_2015/training/$v"/*_10.png; do b=$(basename "$f" _10.png); ln -s "$f" "$R/$v/${b}_11.png"; done
done
ln_dir "$S/kitti_2015/training/disp_occ_0" "$R/disp_occ_0"
ln_files "$S/kitti_2015/training/disp_occ_0" "$R/disp_occ_1"
# InStereo2K as released: train/part1/<scene>/
ln_dir "$S/instereo2k/train" "$P/demos/instereo2k-parts/InStereo2k/train"
echo "trees built under $T"
