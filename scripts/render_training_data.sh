#!/bin/bash
# Renders the training sets of a training stage (docs/TRAINING.md) and installs the real photos, so
# that the stage can start; scripts/train_shipped_weights.sh calls it first. Every set is
# deterministic from its seed, and a rerun renders only the frames that are missing (5-11 frames/s
# with 2 workers on a 2-core machine with nothing else running).
#   bash scripts/render_training_data.sh [stageN|all]     (default: all; N: 8, 9, 11-32, 34-39)
#   bash scripts/render_training_data.sh --list stageN    the stage's set folders, one a line; renders nothing
# The table below is the one record of which sets each stage trains on. Sizes: stage 8 about 45 000
# frames (2.5 hours on a fresh machine), stage 11 27 000, stage 15 24 000, stage 16 42 000, stage 17
# 50 000, stage 18 54 000, stage 19 62 000, stages 20 and 21 30 000, stage 22 18 000 (the first
# parts of stage 20's scenes, their people with WHO-calibrated bodies), stage 23 24 500 (stage 22's
# sets with the approach scenes of v13 whole and v14's first half, WHO-calibrated: 8000 frames),
# stages 24 and 25 32 500 (stage 23's sets and 8000 new scenes with WHO-calibrated people), stages 26, 27,
# 29, 30 and 31 stage 23's 24 500, stage 28 stage 24's 32 500, stage 32 stage 23's and v24-robot-scenes-who: 26 500, stages 34 and 35 stage 23's 24 500,
# stages 36 and 37 stage 24's 32 500, stages 38 and 39 stage 23's 24 500.
set -euo pipefail
cd "$(dirname "$0")/.."
HDES=${HDES:-.venv/bin/hdes}
RUNS=${RUNS:-runs}
LIST=false
if [ "${1:-}" = --list ]; then LIST=true; shift; fi
WHICH=${1:-all}
CAD60="--preset cad60"
EPFL="--preset epfl --width 256 --height 212"
ROBOT="--preset robot --width 320 --height 240"
SCENES="--sequence-length 1"      # one scene per frame, as the test sets
NEAR="--sequence-length 5 --person-distance 0.4 2.5"   # people near the camera, cut by the bottom edge
WHO="--body-heights who"          # people's ages and heights as anny's WHO calibration has them (since stage 22)
# set | the stages that train on it | its `hdes data synth` options
TABLE="
v3-cad60           | 8 9 11 12 13 14                | $CAD60 --frames 3000 --seed 300
v3-epfl            | 8 9 11 12 13 14                | $EPFL --frames 1000 --seed 301
v2-train           | 8 9 11 12 13 14                | --preset cad60 --width 160 --height 120 --randomize --sequence-length 4 --frames 8824 --seed 200
v5-cad60           | 8 9                            | $CAD60 --frames 12000 --seed 302
v5-epfl            | 8 9                            | $EPFL --frames 4000 --seed 303
v6-robot           | 8 9                            | $ROBOT --frames 4000 --seed 304
v7-cad60           | 8 9                            | $CAD60 --frames 12000 --seed 305
v9-epfl            | 9                              | $EPFL --frames 8000 --seed 306
v9-robot           | 9                              | $ROBOT --frames 4000 --seed 307
v11-cad60-scenes   | 11 15                          | $CAD60 $SCENES --frames 8000 --seed 310
v11-epfl-scenes    | 11 15                          | $EPFL $SCENES --frames 4000 --seed 311
v11-robot-scenes   | 11 15                          | $ROBOT $SCENES --frames 2000 --seed 312
v11-cad60-scenes   | 12 13 14 16 17 18 19           | $CAD60 $SCENES --frames 16000 --seed 310
v11-epfl-scenes    | 12 13 14 16 17 18 19           | $EPFL $SCENES --frames 8000 --seed 311
v11-robot-scenes   | 12 13 14 16 17 18 19           | $ROBOT $SCENES --frames 4000 --seed 312
v13-cad60-approach | 13 14 15 16 17 18 19 20 21     | $CAD60 --scenario approach --frames 4000 --seed 313
v14-cad60-approach | 14                             | $CAD60 --scenario approach --frames 8000 --seed 314
v15-cad60-near     | 15 16 17 18 19 20 21           | $CAD60 $NEAR --frames 6000 --seed 315
v16-robot-near     | 16 17 18 19 20 21              | $ROBOT $NEAR --frames 4000 --seed 316
v17-epfl-scenes    | 17 18 19                       | $EPFL $SCENES --frames 8000 --seed 317
v18-robot-scenes   | 18 19                          | $ROBOT $SCENES --frames 4000 --seed 318
v19-cad60-scenes   | 19 20 21                       | $CAD60 $SCENES --frames 8000 --seed 319
v20-epfl-scenes    | 20 21                          | $EPFL $SCENES --frames 4000 --seed 320
v20-robot-scenes   | 20 21                          | $ROBOT $SCENES --frames 4000 --seed 321
v22-cad60-scenes-who   | 22 23 24 25 26 27 28 29 30 31 32 34 35 36 37 38 39 | $CAD60 $SCENES $WHO --frames 6000 --seed 319
v22-epfl-scenes-who    | 22 23 24 25 26 27 28 29 30 31 32 34 35 36 37 38 39 | $EPFL $SCENES $WHO --frames 3000 --seed 320
v22-robot-scenes-who   | 22 23 24 25 26 27 28 29 30 31 32 34 35 36 37 38 39 | $ROBOT $SCENES $WHO --frames 3000 --seed 321
v22-cad60-near-who     | 22 23 24 25 26 27 28 29 30 31 32 34 35 36 37 38 39 | $CAD60 $NEAR $WHO --frames 3000 --seed 315
v22-robot-near-who     | 22 23 24 25 26 27 28 29 30 31 32 34 35 36 37 38 39 | $ROBOT $NEAR $WHO --frames 1500 --seed 316
v22-cad60-approach-who | 22                               | $CAD60 --scenario approach $WHO --frames 1500 --seed 313
v13-cad60-approach-who | 23 24 25 26 27 28 29 30 31 32 34 35 36 37 38 39 | $CAD60 --scenario approach $WHO --frames 4000 --seed 313
v14-cad60-approach-who | 23 24 25 26 27 28 29 30 31 32 34 35 36 37 38 39 | $CAD60 --scenario approach $WHO --frames 4000 --seed 314
v24-cad60-scenes-who   | 24 25 28 36 37                   | $CAD60 $SCENES $WHO --frames 4000 --seed 322
v24-epfl-scenes-who    | 24 25 28 36 37                   | $EPFL $SCENES $WHO --frames 2000 --seed 323
v24-robot-scenes-who   | 24 25 28 32 36 37                | $ROBOT $SCENES $WHO --frames 2000 --seed 324
"
STAGES=$(echo "$TABLE" | cut -s -d'|' -f2 | tr ' ' '\n' | grep . | sort -nu | tr '\n' ' ')
if [ "$WHICH" != all ] && ! [[ " $STAGES " == *" ${WHICH#stage} "* && $WHICH == stage* ]]; then
  echo "usage: $0 [--list] [stageN|all], N one of: $STAGES" >&2
  exit 2
fi
while IFS='|' read -r name stages options; do
  name=$(echo $name)
  [ -n "$name" ] || continue
  if [ "$WHICH" = all ] || [[ " $stages " == *" ${WHICH#stage} "* ]]; then
    if $LIST; then echo "$RUNS/data/$name"; else $HDES data synth --workers 2 --out "$RUNS/data/$name" $options; fi
  fi
done <<< "$TABLE" | if $LIST; then awk '!seen[$0]++'; else cat; fi
$LIST || bash scripts/install_real_photos.sh
