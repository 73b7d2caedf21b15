#!/bin/bash
# Reproduces src/hdes/weights/hdesnet_cad60.safetensors (docs/MODEL_CARD.md) on a CPU.
# Every step is resumable: rerun the script after a kill and it continues where it stopped.
#   bash scripts/train_shipped_weights.sh          # ~2 h on a 2-core CPU, data included
set -euo pipefail
cd "$(dirname "$0")/.."
HDES=${HDES:-.venv/bin/hdes}
PY=${PY:-.venv/bin/python}
RUNS=${RUNS:-runs}

# stage 1: 2000 one-person CAD-60-like frames, 30 epochs from scratch.
# STAGE1=weights.safetensors skips it and starts stage 2 from those weights instead.
if [ -z "${STAGE1:-}" ]; then
  $HDES data synth --out $RUNS/data/cad60-train --preset cad60 --frames 2000 --seed 100 --workers 2
  if [ -f $RUNS/ship-hdesnet/last.pt ]; then
    $HDES train --resume $RUNS/ship-hdesnet
  else
    $HDES train --model hdesnet --data $RUNS/data/cad60-train --out $RUNS/ship-hdesnet \
      --recipe quick --epochs 30 --lr-step-epochs 10 --lr-gamma 0.5 --batch-size 16 --lr 2e-3 \
      --resize 120x160 --workers 2 --ckpt-every-steps 50 --seed 0
  fi
  STAGE1=$RUNS/ship-hdesnet/best.pt
fi

# stage 2: 4000 fresh frames with 1-3 people, person pixels weighted 5x in the depth loss
$HDES data synth --out $RUNS/data/cad60-multi --preset cad60 --frames 4000 --seed 200 \
  --min-people 1 --max-people 3 --sequence-length 10 --workers 2
if [ -f $RUNS/ship2-hdesnet/last.pt ]; then
  $HDES train --resume $RUNS/ship2-hdesnet
else
  $HDES train --model hdesnet --data $RUNS/data/cad60-multi --out $RUNS/ship2-hdesnet \
    --init $STAGE1 --recipe quick --epochs 10 --lr-step-epochs 3 --lr-gamma 0.5 \
    --batch-size 16 --lr 1e-3 --person-depth-weight 4 --color-jitter 0.2 \
    --resize 120x160 --workers 2 --ckpt-every-steps 50 --seed 1
fi

# the best epoch (validation RMSE) as fp16 safetensors inside the package
$PY - "$RUNS/ship2-hdesnet/best.pt" <<'EOF'
import sys
from hdes.deploy.predictor import default_model_path
from hdes.engine.checkpoint import load_checkpoint, save_weights
save_weights(default_model_path(), load_checkpoint(sys.argv[1]))
print("wrote", default_model_path())
EOF
$PY benchmarks/evaluate_shipped.py --frames 200
