#!/bin/bash
# Renders the training sets of a training stage (docs/TRAINING.md) and installs the real photos, so
# that the stage can start; scripts/train_shipped_weights.sh calls it first. Every set is
# deterministic from its seed, and a rerun renders only the frames that are missing (about 5 frames/s
# with 2 workers on a 2-core machine with nothing else running).
#   bash scripts/render_training_data.sh [stage8|stage9|stage11|stage12|stage13|stage14|stage15|stage16|stage17|stage18|stage19|all]     (default: all)
# stage8: the shipped weights' sets (about 45 000 frames, 2.5 hours on a fresh machine); stage9: stage 8's
# plus two (57 000); stage11: the sets of one scene per frame plus the three smallest older sets
# (27 000, of which v11's 14 000 render in about 45 minutes: a fresh machine renders and trains stage 11 in one sitting);
# stage12: stage 11's sets with the v11 sets whole (41 000: the second halves of the v11 sets were cut from stage 11);
# stage13: stage 12's plus 4000 frames of the approach scenario (one person walks up, another crosses; 200 scenes);
# stage14: stage 13's plus 8000 more frames of that scenario (400 scenes).
# stage15: near range: 6000 CAD-60-like frames with people 0.4-2.5 m away (1200 scenes), with stage 11's
# sets (the first halves of the v11 sets) and v13's crossings as replay (24 000, about an hour).
# stage16: stage 15's near set plus the same for the robot camera (4000 frames, 800 scenes), with the v11
# sets whole and v13's crossings as replay (42 000; about 1.5 hours on a fresh machine).
# stage17: stage 16's sets plus 8000 new EPFL-like scenes, one per frame (v17-epfl-scenes; 50 000 in all).
# stage18: stage 17's sets plus 4000 new robot-camera scenes, one per frame (v18-robot-scenes; 54 000 in all).
# stage19: stage 18's sets plus 8000 new CAD-60-like scenes, one per frame (v19-cad60-scenes; 62 000 in all).
set -euo pipefail
cd "$(dirname "$0")/.."
HDES=${HDES:-.venv/bin/hdes}
RUNS=${RUNS:-runs}
WHICH=${1:-all}
case $WHICH in stage8|stage9|stage11|stage12|stage13|stage14|stage15|stage16|stage17|stage18|stage19|all) ;; *) echo "usage: $0 [stage8|stage9|stage11|stage12|stage13|stage14|stage15|stage16|stage17|stage18|stage19|all]" >&2; exit 2;; esac
synth() { $HDES data synth --workers 2 "$@"; }
if [ "$WHICH" = stage15 ] || [ "$WHICH" = stage16 ] || [ "$WHICH" = stage17 ] || [ "$WHICH" = stage18 ] || [ "$WHICH" = stage19 ] || [ "$WHICH" = all ]; then  # stage 15's (sitting 16): people near the camera, cut by the bottom edge
  synth --out $RUNS/data/v15-cad60-near --preset cad60 --frames 6000 --seed 315 --sequence-length 5 --person-distance 0.4 2.5
fi
if [ "$WHICH" = stage16 ] || [ "$WHICH" = stage17 ] || [ "$WHICH" = stage18 ] || [ "$WHICH" = stage19 ] || [ "$WHICH" = all ]; then  # stage 16's (sitting 16): the same for the robot camera
  synth --out $RUNS/data/v16-robot-near --preset robot --frames 4000 --width 320 --height 240 --seed 316 --sequence-length 5 --person-distance 0.4 2.5
fi
if [ "$WHICH" != stage15 ] && [ "$WHICH" != stage16 ] && [ "$WHICH" != stage17 ] && [ "$WHICH" != stage18 ] && [ "$WHICH" != stage19 ]; then  # stages 3-14: 20-frame sequences of CAD-60-like and EPFL-like scenes, 4-frame randomised ones
  synth --out $RUNS/data/v3-cad60 --preset cad60 --frames 3000 --seed 300
  synth --out $RUNS/data/v3-epfl --preset epfl --frames 1000 --width 256 --height 212 --seed 301
  synth --out $RUNS/data/v2-train --preset cad60 --frames 8824 --width 160 --height 120 --randomize --sequence-length 4 --seed 200
fi
if [ "$WHICH" = stage8 ] || [ "$WHICH" = stage9 ] || [ "$WHICH" = all ]; then  # stages 5-10
  synth --out $RUNS/data/v5-cad60 --preset cad60 --frames 12000 --seed 302
  synth --out $RUNS/data/v5-epfl --preset epfl --frames 4000 --width 256 --height 212 --seed 303
  synth --out $RUNS/data/v6-robot --preset robot --frames 4000 --width 320 --height 240 --seed 304
  synth --out $RUNS/data/v7-cad60 --preset cad60 --frames 12000 --seed 305
fi
if [ "$WHICH" = stage9 ] || [ "$WHICH" = all ]; then  # stage 9's new sets (sitting 8): EPFL-like and robot-camera scenes
  synth --out $RUNS/data/v9-epfl --preset epfl --frames 8000 --width 256 --height 212 --seed 306
  synth --out $RUNS/data/v9-robot --preset robot --frames 4000 --width 320 --height 240 --seed 307
fi
if [ "$WHICH" != stage8 ] && [ "$WHICH" != stage9 ]; then  # stage 11's (sitting 11): one scene per frame, as the test sets
  halves=$([ "$WHICH" = stage11 ] || [ "$WHICH" = stage15 ] && echo 1 || echo 2)  # of each v11 set: stages 11 and 15 train on the first, 12-14 and 16-19 on both
  synth --out $RUNS/data/v11-cad60-scenes --preset cad60 --frames $((8000 * halves)) --seed 310 --sequence-length 1
  synth --out $RUNS/data/v11-epfl-scenes --preset epfl --frames $((4000 * halves)) --width 256 --height 212 --seed 311 --sequence-length 1
  synth --out $RUNS/data/v11-robot-scenes --preset robot --frames $((2000 * halves)) --width 320 --height 240 --seed 312 --sequence-length 1
fi
if [ "$WHICH" = stage13 ] || [ "$WHICH" = stage14 ] || [ "$WHICH" = stage15 ] || [ "$WHICH" = stage16 ] || [ "$WHICH" = stage17 ] || [ "$WHICH" = stage18 ] || [ "$WHICH" = stage19 ] || [ "$WHICH" = all ]; then  # stage 13's (sitting 14): crossings, as in the demo and the development clips
  synth --out $RUNS/data/v13-cad60-approach --preset cad60 --frames 4000 --seed 313 --scenario approach
fi
if [ "$WHICH" = stage14 ] || [ "$WHICH" = all ]; then  # stage 14's (sitting 15): more crossings
  synth --out $RUNS/data/v14-cad60-approach --preset cad60 --frames 8000 --seed 314 --scenario approach
fi
if [ "$WHICH" = stage17 ] || [ "$WHICH" = stage18 ] || [ "$WHICH" = stage19 ] || [ "$WHICH" = all ]; then  # stage 17's (sitting 17): new EPFL-like scenes, the set stage 16 did not move
  synth --out $RUNS/data/v17-epfl-scenes --preset epfl --frames 8000 --width 256 --height 212 --seed 317 --sequence-length 1
fi
if [ "$WHICH" = stage18 ] || [ "$WHICH" = stage19 ] || [ "$WHICH" = all ]; then  # stage 18's (sitting 18): new robot-camera scenes, the camera with the largest error
  synth --out $RUNS/data/v18-robot-scenes --preset robot --frames 4000 --width 320 --height 240 --seed 318 --sequence-length 1
fi
if [ "$WHICH" = stage19 ] || [ "$WHICH" = all ]; then  # stage 19's (sitting 18): new CAD-60-like scenes, where stage 18's clips read worse
  synth --out $RUNS/data/v19-cad60-scenes --preset cad60 --frames 8000 --seed 319 --sequence-length 1
fi
bash scripts/install_real_photos.sh
