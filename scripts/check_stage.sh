#!/bin/bash
# The release checks of a finished training stage, and the model card's measurements of it.
#   bash scripts/check_stage.sh runs/v4-hdesnet stage4 [last|best|WEIGHTS]
#   (WEIGHTS: a weights file, e.g. the step scripts/choose_step.py chose from RUN/steps/, or an average)
#   SHIPPED=src/hdes/weights/hdesnet_cad60_240x320.safetensors bash scripts/check_stage.sh ...
#   ships a candidate that passes as other weights beside the default, judged against the committed
#   file it would replace (against the default while there is none); name the file in SHIPPED_WEIGHTS
#   (src/hdes/deploy/predictor.py) first, so that the release tests run it too.
# 1. publish_weights.py: the latest fp32 weights always; the shipped fp16 weights only if the
#    candidate passes the selection rule on the three 1600-scene selection sets (see its docstring).
# 2. If it was published: its fusion calibration is measured and stored in it (the calibration
#    clips, benchmarks/tracking_fusion.py --calibrate; since sitting 22 all clips here are the twins
#    with WHO-calibrated people, --body-heights who), then tests/test_run.py (a single-frame person,
#    the demo clip) and tests/test_deploy.py (since sitting 26: exports, reduced-precision agreement
#    on the shipped model) must pass with it, and so must the tracking check (scripts/tracking_check.py: the
#    development clips, the candidate against the committed weights) and the speed-path check
#    (scripts/speed_path_check.py: the people measured at the network's output size against the
#    prediction upsampled to the frame, on the 360 development frames); both since sitting 18. Else
#    the shipped weights are restored ("held back"). The calibration comes first: the fused distances
#    the tests check depend on it.
# 3. Fresh-scene test sets (seeds 9000+; and their twins with WHO-calibrated people, since sitting 22) and the real-footage check at the network's input and at
#    480x640, written to docs/*_STAGE.json and pictures. Real footage is measured, never used to choose.
# 4. The learning curve (docs/learning_curve_STAGE.png) and the run's log (docs/training_log_STAGE.csv):
#    committed with the rest, they outlive the run folder (sitting 8 got a fresh machine without stage 8's).
set -euo pipefail
cd "$(dirname "$0")/.."
RUN=${1:?usage: check_stage.sh RUN STAGE [last|best|WEIGHTS]}
STAGE=${2:?usage: check_stage.sh RUN STAGE [last|best|WEIGHTS]}
CANDIDATE=${3:-last}
PYTHON=${PYTHON:-.venv/bin/python}
DEFAULT=src/hdes/weights/hdesnet_cad60.safetensors
SHIPPED=${SHIPPED:-$DEFAULT}                          # where a candidate that passes goes
# what it is judged against: the committed file it would replace, else the default
if git cat-file -e HEAD:$SHIPPED 2> /dev/null; then COMMITTED=$SHIPPED; else COMMITTED=$DEFAULT; fi
case $CANDIDATE in best|last) WEIGHTS=$RUN/$CANDIDATE.pt ;; *) WEIGHTS=$CANDIDATE ;; esac

$PYTHON scripts/publish_weights.py "$RUN" --candidate "$CANDIDATE" --ship-to $SHIPPED
if [ -n "$(git status --porcelain -- $SHIPPED)" ]; then   # written (a new file, or new weights)
  # the clips' twins with WHO-calibrated people, as the selection sets (since sitting 22)
  $PYTHON benchmarks/tracking_fusion.py --calibrate --model $SHIPPED --clips 60 --clips-dir runs/tracking_clips --body-heights who \
    --json docs/tracking_calibration_$STAGE.json
  DEV="--clips 6 --frames 60 --scenario approach --first-seed 9300 --no-demo --clips-dir runs/dev_clips --body-heights who"
  git show HEAD:$COMMITTED > runs/committed_weights.safetensors
  $PYTHON benchmarks/tracking_fusion.py $DEV --model runs/committed_weights.safetensors --json runs/tracking_dev_committed.json
  $PYTHON benchmarks/tracking_fusion.py $DEV --model $SHIPPED --json docs/tracking_dev_$STAGE.json
  $PYTHON benchmarks/person_statistic.py --models $SHIPPED --data runs/dev_clips/approach-930[0-5]-60-who --json docs/person_statistic_$STAGE.json
  if $PYTHON -m pytest -q tests/test_run.py tests/test_deploy.py && $PYTHON scripts/tracking_check.py docs/tracking_dev_$STAGE.json runs/tracking_dev_committed.json \
      && $PYTHON scripts/speed_path_check.py docs/person_statistic_$STAGE.json $SHIPPED; then
    echo "check_stage: $WEIGHTS is the new shipped model"
  else
    git checkout -- $SHIPPED 2> /dev/null || rm $SHIPPED   # the committed weights, or none
    echo "check_stage: $WEIGHTS held back: tests/test_run.py or tests/test_deploy.py, the tracking check or the speed-path check fails with it; the shipped weights are unchanged"
  fi
fi
$PYTHON benchmarks/evaluate_shipped.py --weights "$WEIGHTS" --out docs/model_card_eval_$STAGE.json \
  --figures docs/fresh_scenes_$STAGE.jpg
$PYTHON benchmarks/evaluate_shipped.py --weights "$WEIGHTS" --body-heights who --out docs/model_card_eval_${STAGE}_who.json
$PYTHON benchmarks/real_footage.py --model "$WEIGHTS" --out docs/real_footage_$STAGE.json \
  --sheet docs/real_footage_$STAGE.jpg
$PYTHON benchmarks/real_footage.py --model "$WEIGHTS" --input-hw 480x640 --out docs/real_footage_${STAGE}_480x640.json \
  --sheet docs/real_footage_${STAGE}_480x640.jpg
cp "$RUN/log.csv" docs/training_log_$STAGE.csv
$PYTHON scripts/learning_curve.py "$RUN" --out docs/learning_curve_$STAGE.png
