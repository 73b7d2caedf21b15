#!/bin/bash
# Renders the training sets of the shipped weights (docs/TRAINING.md) and installs the real photos, so
# that a training stage can start; scripts/train_shipped_weights.sh calls it first. Every set is
# deterministic from its seed, and a rerun renders only the frames that are missing (about 5 frames/s
# with 2 workers on a 2-core machine: about 2 hours for all of them on a fresh machine).
#   bash scripts/render_training_data.sh
set -euo pipefail
cd "$(dirname "$0")/.."
HDES=${HDES:-.venv/bin/hdes}
RUNS=${RUNS:-runs}
$HDES data synth --out $RUNS/data/v3-cad60 --preset cad60 --frames 3000 --workers 2 --seed 300
$HDES data synth --out $RUNS/data/v3-epfl --preset epfl --frames 1000 --width 256 --height 212 --workers 2 --seed 301
$HDES data synth --out $RUNS/data/v2-train --preset cad60 --frames 8824 --width 160 --height 120 \
  --workers 2 --randomize --sequence-length 4 --seed 200
$HDES data synth --out $RUNS/data/v5-cad60 --preset cad60 --frames 12000 --workers 2 --seed 302
$HDES data synth --out $RUNS/data/v5-epfl --preset epfl --frames 4000 --width 256 --height 212 --workers 2 --seed 303
$HDES data synth --out $RUNS/data/v6-robot --preset robot --frames 4000 --width 320 --height 240 --workers 2 --seed 304
$HDES data synth --out $RUNS/data/v7-cad60 --preset cad60 --frames 12000 --workers 2 --seed 305
# stage 9's new sets (sitting 8): more EPFL-like scenes (1-5 people, the weakest test set) and robot-camera scenes
$HDES data synth --out $RUNS/data/v9-epfl --preset epfl --frames 8000 --width 256 --height 212 --workers 2 --seed 306
$HDES data synth --out $RUNS/data/v9-robot --preset robot --frames 4000 --width 320 --height 240 --workers 2 --seed 307
bash scripts/install_real_photos.sh
