#!/bin/bash
# Reproduces the shipped HDES-Net weights (docs/MODEL_CARD.md) on a CPU, in resumable stages:
# rerun the script after a kill, or in the next sitting, and it continues where it stopped.
#   bash scripts/train_shipped_weights.sh
# Stage 1 (v1, 2000 CAD-60-like frames from scratch) made the weights that stage 2 starts from;
# stage 2 fine-tunes them on randomised scenes mixed with real person-free photos, in a
# canonical camera. At the end: python scripts/publish_weights.py runs/v2-hdesnet, then commit.
set -euo pipefail
cd "$(dirname "$0")/.."
HDES=${HDES:-.venv/bin/hdes}
RUNS=${RUNS:-runs}
FRAMES=${FRAMES:-8824}
# where stage 2 starts: the latest fp32 weights committed by the last sitting, else the v1 weights
INIT=${INIT:-checkpoints/hdesnet_latest_fp32.safetensors}
[ -f "$INIT" ] || INIT=src/hdes/weights/hdesnet_cad60.safetensors

# randomised frames rendered at the training size (160x120), 4-frame sequences
$HDES data synth --out $RUNS/data/v2-train --preset cad60 --frames $FRAMES --width 160 --height 120 \
  --workers 2 --randomize --sequence-length 4 --seed 200
bash scripts/install_real_photos.sh

if [ -f $RUNS/v2-hdesnet/last.pt ]; then
  $HDES train --resume $RUNS/v2-hdesnet
else
  $HDES train --model hdesnet --data $RUNS/data/v2-train --out $RUNS/v2-hdesnet --init "$INIT" \
    --recipe finetune --epochs ${EPOCHS:-3} --batch-size 16 --lr ${LR:-1e-3} --resize 120x160 \
    --canonical-focal-ratio 0.809375 --depth-loss ${DEPTH_LOSS:-silog} --person-depth-weight ${PERSON_WEIGHT:-2} \
    --photo-negatives 0.1 --photo-backgrounds 0.3 --photo-textures 0.3 \
    --workers 2 --ckpt-every-steps 50 --val-every-steps 400 --val-metric person_distance_rel --seed 0
fi
