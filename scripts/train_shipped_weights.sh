#!/bin/bash
# Reproduces src/hdes/weights/hdesnet_cad60.safetensors (docs/MODEL_CARD.md) on a CPU.
# Every step is resumable: rerun the script after a kill and it continues where it stopped.
#   bash scripts/train_shipped_weights.sh          # ~55 min on a 2-core CPU, data included
set -euo pipefail
cd "$(dirname "$0")/.."
HDES=${HDES:-.venv/bin/hdes}
PY=${PY:-.venv/bin/python}
RUNS=${RUNS:-runs}

# 2000 one-person CAD-60-like frames, 30 epochs from scratch
$HDES data synth --out $RUNS/data/cad60-train --preset cad60 --frames 2000 --seed 100 --workers 2
if [ -f $RUNS/ship-hdesnet/last.pt ]; then
  $HDES train --resume $RUNS/ship-hdesnet
else
  $HDES train --model hdesnet --data $RUNS/data/cad60-train --out $RUNS/ship-hdesnet \
    --recipe quick --epochs 30 --lr-step-epochs 10 --lr-gamma 0.5 --batch-size 16 --lr 2e-3 \
    --resize 120x160 --workers 2 --ckpt-every-steps 50 --seed 0
fi

# the best epoch (validation RMSE) as fp16 safetensors inside the package, then the model card's test sets
$PY - "$RUNS/ship-hdesnet/best.pt" <<'EOF'
import sys
from hdes.deploy.predictor import default_model_path
from hdes.engine.checkpoint import load_checkpoint, save_weights
save_weights(default_model_path(), load_checkpoint(sys.argv[1]))
print("wrote", default_model_path())
EOF
$PY benchmarks/evaluate_shipped.py --frames 200
