#!/bin/bash
# Reproduces the shipped HDES-Net weights (docs/MODEL_CARD.md) on a CPU, in resumable stages:
# rerun the script after a kill, or in the next sitting, and it continues where it stopped.
#   bash scripts/train_shipped_weights.sh
# Stage 1 (v1, 2000 CAD-60-like frames from scratch) and stage 2 (randomised scenes and real
# person-free photos, canonical camera) made the weights this stage starts from: see docs/TRAINING.md.
# Stage 3 mixes the randomised frames with plain CAD-60-like and EPFL-like frames rendered larger than
# the network input and downscaled (as the Predictor does), and uses fewer photo negatives.
# Stage 4 trained on the same data from stage 3 with zoom-out: half the samples are shrunk 0.3-1x
# into a mirrored canvas, so that people 10-30 px tall at the input are common.
# Stage 5 added 16 000 frames (v5 sets) and the person distance loss (each person's mean log depth
# error; benchmarks/loss_ablation.py chose it), 3 epochs from stage 4.
# Stage 6 added 4000 frames of the robot preset (90° camera, 320x240) and scored the segmentation
# at the labels' size with a soft person-IoU term (the ablation chose it), 3 epochs from stage 5;
# its masks were better, its distances not, and it was not shipped.
# Stage 7 added 12 000 CAD-60-like frames (v7 set) and the stride-2 refinement of the segmentation
# (--model-option refine=true, grown from the stage-6 fp32 weights), 2 epochs; its masks were much
# better, its CAD-60-like distances 0.57 points worse than stage 5's, and it was not shipped.
# Stage 8 continued stage 7 on the same data with the person distance loss x3 (a 300-step ablation
# from stage 7 chose it: docs/loss_ablation_stage7.json), 1 epoch at peak lr 2e-4; it was shipped.
# Stage 9 continued stage 8 with its recipe on stage 8's data plus 8000 EPFL-like and 4000
# robot-camera frames (v9 sets: about 52 600 training frames), 1 epoch at peak lr 2e-4; not shipped.
# Stage 10 continued stage 9 on the same data with the person distance loss x6; not shipped.
# Stage 11 started again from stage 8 (the shipped weights' fp32) with stage 8's recipe, on many more
# scenes: sets of one scene per frame (v11, halved in sitting 12 to 14 000 frames and scenes, where stage
# 9's 51 000 frames held about 4600) plus the three smallest older sets, 1 epoch; not shipped.
# Stage 12 (defined in sitting 13 before it trained) continued stage 11 (its last step's fp32,
# committed in fdab448) with the same recipe on the v11 sets whole (28 000 scenes: the second halves
# are new to the network) plus the same three older sets, 1 epoch; not shipped.
# Stage 13 (defined in sitting 14 before it trained) continued stage 12 (its last step's fp32,
# committed in e2ef065) with the same recipe on stage 12's sets plus 4000 frames of the approach
# scenario (v13-cad60-approach: one person walks up to the camera while another crosses, 200 scenes),
# 1 epoch; it won the selection sets and was held back by the speed-path check (5.06 % against 5 %).
# Stage 14 (defined in sitting 15 before it trained) continued stage 13 (its last step's fp32,
# committed in 7e11a16) with the same recipe on stage 13's sets plus 8000 more frames of the
# approach scenario (v14-cad60-approach, seed 314, 400 scenes), 1 epoch.
# Stage 15 (defined in sitting 16 before it trained) continued stage 14 (its last step's fp32,
# committed in 0e993d4) with the same recipe on people near the camera: 6000 CAD-60-like frames
# with people 0.4-2.5 m away (v15-cad60-near, seed 315, 1200 scenes), with the first halves of the
# v11 sets and v13's crossings as replay (24 000 frames), 1 epoch; shipped, and it lost the
# cross-camera target (1.64x) with half of stage 14's robot-camera frames.
# Stage 16 (defined at the end of sitting 16 before it trained) continued stage 15 (its last step's
# fp32, committed in 105c66d) with the same recipe on v15-cad60-near plus the same for the robot
# camera (v16-robot-near: 4000 frames, people 0.4-2.5 m away, seed 316, 800 scenes), with the v11 sets
# whole (16 000 / 8000 / 4000) and v13's crossings as replay (42 000 frames), 1 epoch; judged on three
# selection sets, the robot camera's added (scripts/publish_weights.py); not shipped (pooled -0.11
# points, -0.28 to +0.06: robot-camera -0.63, CAD-60-like -0.12, EPFL-like +0.12).
# Stage 17 (defined in sitting 17 before it trained) continued stage 16 (its last step's fp32,
# committed in eb53a85) with the same recipe on stage 16's sets plus 8000 new EPFL-like scenes, one
# per frame (v17-epfl-scenes, seed 317): 50 000 frames, 1 epoch; it passed the selection sets (pooled
# -0.38 points, -0.57 to -0.20) and was held back in sitting 18 by the new tracking check (ID switches).
# Stage 18 (defined in sitting 18 before it trained) continued stage 17 (its last step's fp32,
# committed in 92c603b) with the same recipe on stage 17's sets plus 4000 new robot-camera scenes,
# one per frame (v18-robot-scenes, seed 318): 54 000 frames, 1 epoch; shipped in sitting 18 (pooled
# -0.66 points, -0.87 to -0.47).
# Stage 19 (defined at the end of sitting 18 before it trained) continued stage 18 (its last step's
# fp32, committed in 25cf245) with the same recipe on stage 18's sets plus 8000 new CAD-60-like
# scenes, one per frame (v19-cad60-scenes, seed 319): 62 000 frames, 1 epoch; not shipped (sitting
# 20: pooled +0.13 points, -0.03 to +0.28; CAD-60-like +0.36 and robot camera +0.40, both worse).
# Stage 20 (defined in sitting 20 before it trained) started again from stage 18 (the shipped
# weights' fp32, committed in 25cf245), with the same recipe, on the sets with the fewest passes: 4000
# new EPFL-like and 4000 new robot-camera scenes, one per frame (v20-epfl-scenes, seed 320;
# v20-robot-scenes, seed 321), stage 19's v19-cad60-scenes, the near-range and approach sets: 30 000
# frames, 1 epoch; not shipped (sitting 20: pooled +0.21 points, +0.04 to +0.35).
# Stage 21 (defined in sitting 21 before it trained) was stage 20 at a quarter of the peak learning
# rate (5e-5), keeping the fp32 weights of every validated step (--keep-validated); not shipped (a tie).
# Stage 22 (defined in sitting 22 before it trained) changes what the network sees: the
# people of stage 20's scenes (their first parts: 18 000 frames, the same seeds) with WHO-calibrated
# bodies (--body-heights who: adults 18-77 years, 1.74 / 1.63 m, instead of 1.79 +- 0.23 m), from
# stage 18 at stage 8's peak lr 2e-4, 1 epoch. Its sets are the rows of
# scripts/render_training_data.sh that name stage 22; its validation split is v22-cad60-near-who's.
# Stage 22 passed the selection rule and failed the tracking check (ID switches on the development
# clips' crossings; not shipped).
# Stage 23 (defined in sitting 23 before it trained): stage 22's recipe and start
# (stage 18) on stage 22's sets with more crossings: the WHO-calibrated twins of v13-cad60-approach
# whole (4000 frames, seed 313; stage 22 had its first 1500) and of v14-cad60-approach's first half
# (4000 frames, seed 314): 24 500 frames, a third of them approach scenes, as stage 14 had a quarter;
# shipped in sitting 23.
# Stage 24 (defined in sitting 23 before it trained) continued stage 23 (its fp32,
# committed in 75a8721) with the same recipe on stage 23's sets plus 8000 new scenes, one per frame,
# with WHO-calibrated people: 4000 CAD-60-like (v24-cad60-scenes-who, seed 322), 2000 EPFL-like
# (seed 323) and 2000 robot-camera (seed 324): 32 500 frames, 1 epoch; a tie, not shipped.
# Stage 25 (defined at the end of sitting 23 before it trained) started again from stage 18
# (25cf245), as stage 23 did, with the same recipe on stage 24's sets: every set with WHO-calibrated
# people, 32 500 frames, seen in one pass; a tie, not shipped.
# Stage 26 (defined in sitting 25 before it trained) is stage 23 (its sets, recipe and start, stage
# 18) with zoom-in: 30 % of the samples are crops around a random person pixel, their sides 0.5-1x
# the frame's, enlarged to 120x160 from frames cached at 240x320 (--zoom-in 0.3 --zoom-in-min-ratio
# 0.5 --frame-cache-size 240x320); reproduced by this script at commit 06be4c7.
# Stage 27 (defined in sitting 26 before it trained) is stage 23 (its sets, recipe and start) with
# the decoder grown from 96 to 128 channels (--model-option channels=128); a tie, not shipped;
# reproduced by this script at commit c023bb0.
# Stage 28 (defined in sitting 27 before it trained) continued the shipped stage 26 (its fp32,
# committed in 2588fa2) with stage 26's recipe (zoom-in) on stage 24's sets: stage 23's and 8000
# scenes with WHO-calibrated people that stage 26 never saw (v24-*-scenes-who), 1 epoch; not shipped
# (sitting 28: pooled +0.16 points); reproduced by this script at commit 34d1814.
# Stage 29 (defined in sitting 28 before it trained) was stage 26 (its sets, start and recipe:
# stage 23's sets from stage 18) with the zoom-in on half the samples instead of 30 %; not shipped
# (sitting 28: pooled +0.23 points); reproduced by this script at ffc2460 with --zoom-in 0.5 and --seed 0.
# Stage 30 (defined in sitting 28 before it trained) was stage 26 exactly with another seed (--seed 1):
# two runs of one recipe differ as much as any two stages (sitting 28: pooled +0.25 points); not
# shipped; reproduced by this script at ffc2460 with --seed 1.
# Stage 31 (defined in sitting 29 before it trained) was stage 26 exactly with a third seed (--seed 2);
# not shipped, nor were the weight averages of stages 26 + 30 and 26 + 30 + 31 (sitting 29);
# reproduced by this script at ffc2460.
# Stage 32 (defined in sitting 29 before it trained) was stage 26's recipe and start on stage 23's
# sets plus 2000 robot-camera scenes with WHO-calibrated people (v24-robot-scenes-who, seed 324):
# 26 500 frames, seed 0; stage 33 the same with --seed 1. Neither they nor their weight average
# shipped (sitting 30); reproduced by this script at 34e506a.
# Stage 34 (defined in sitting 31 before it trained) is stage 26's recipe and sets at twice the
# input size, 240x320 (--resize 240x320; the frame caches stay 240x320, so zoom-in crops are
# enlarged), continuing the shipped stage 26 (its fp32, committed in 2588fa2), 1 epoch, seed 0;
# stage 35 the same with --seed 1. Their weight average shipped in sitting 33 as the opt-in
# hdesnet-240x320; reproduced by this script at 844ae5b (stage 35 with SEED=1 RUN=runs/v35-hdesnet).
# Stage 36 (defined in sitting 33 before it trained) was stage 34 on stage 24's sets: stage 23's and
# 8000 scenes with WHO-calibrated people (v24-*-scenes-who, 32 500 frames), from stage 26, 1 epoch,
# seed 0; stage 37 the same with --seed 1. Their weight average tied with the shipped 240x320 weights
# (sitting 34); reproduced by this script at 3410053 (stage 37 with SEED=1 RUN=runs/v37-hdesnet).
# Stage 38 (this script, defined in sitting 35 before it trained) is stage 34 (stage 23's sets,
# 240x320, from stage 26) with two passes over the data instead of one (--epochs 2, the one-cycle
# schedule stretched over both) and bf16 autocast (--precision bf16, 1.68x fp32's speed here:
# docs/TRAINING.md, sitting 34, item 9), seed 0. Stage 39 is the same with SEED=1 RUN=runs/v39-hdesnet.
# The recipe is judged by the weight average of both against the shipped 240x320 weights:
#   python scripts/average_weights.py runs/v38-hdesnet/last.pt runs/v39-hdesnet/last.pt \
#     --against src/hdes/weights/hdesnet_cad60_240x320.safetensors
set -euo pipefail
cd "$(dirname "$0")/.."
HDES=${HDES:-.venv/bin/hdes}
RUNS=${RUNS:-runs}
STAGE=stage38
RUN=${RUN:-$RUNS/v38-hdesnet}
# where the stage starts: stage 26's fp32 weights, committed in 2588fa2 (checkpoints/ holds the latest stage's)
INIT=${INIT:-$RUNS/stage26_fp32.safetensors}
if [ ! -f "$INIT" ]; then
  mkdir -p "$(dirname "$INIT")"
  git show 2588fa2:checkpoints/hdesnet_latest_fp32.safetensors > "$INIT.tmp" && mv "$INIT.tmp" "$INIT"
fi

HDES=$HDES RUNS=$RUNS bash scripts/render_training_data.sh $STAGE   # deterministic from the seeds; only missing frames render
VALIDATION=$RUNS/data/v22-cad60-near-who   # its test split validates since stage 22 (v15-cad60-near's did for stages 15-21)
MIX=$(RUNS=$RUNS bash scripts/render_training_data.sh --list $STAGE | grep -vx "$VALIDATION")

# On a machine without RUN, the stage continues at the step of the committed fp32 weights when they
# are this run's (publish_weights.py writes them from RUN/last.pt), with the optimiser's moments new.
LATEST=checkpoints/hdesnet_latest_fp32.safetensors
LATEST_RUN=$("$(dirname "$HDES")/python" -c "import sys; from hdes.engine.checkpoint import load_checkpoint, progress_of
c = load_checkpoint(sys.argv[1]); print(c['config']['out'] if progress_of(c) else '')" $LATEST)
if [ -f $RUN/last.pt ]; then
  $HDES train --resume $RUN
elif [ "$LATEST_RUN" = "$RUN" ]; then
  $HDES train --resume $LATEST
else
  $HDES train --model hdesnet --model-option refine=true --data $VALIDATION --mix-data $MIX \
    --out $RUN --init "$INIT" --recipe finetune --epochs ${EPOCHS:-2} --precision bf16 --batch-size 16 --lr ${LR:-2e-4} \
    --resize 240x320 --frame-cache --frame-cache-size 240x320 --canonical-focal-ratio 0.809375 --depth-loss silog --person-depth-weight 2 --person-distance-weight 3 \
    --seg-at-label-size --person-iou-weight 1 \
    --photo-negatives 0.05 --photo-backgrounds 0.2 --photo-textures 0.6 --zoom-out 0.5 --zoom-out-min-scale 0.3 --zoom-in 0.3 --zoom-in-min-ratio 0.5 \
    --workers 2 --ckpt-every-steps 50 --val-every-steps 250 --val-metric person_distance_rel --keep-validated --seed ${SEED:-0}
fi
