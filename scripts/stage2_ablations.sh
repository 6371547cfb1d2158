#!/usr/bin/env bash
# Stage-2 ablations of the default recipe (docs/results.md, "Blending"): from one stage-1 state,
# train the blender (a) as the default recipe, (b) with the official blend loss, (c) on the
# official single-step inputs and (d) without hand projection (the paper's ablation), then
# measure each with the gesture gate and the quick protocol.
#
#   bash scripts/stage2_ablations.sh            # four stage-2 runs after one stage 1
#
# Stage 1 is the default run's: runs/stage1 is trained (or resumed) to the end of stage 1 first;
# every variant then starts there (--init-from, which checks that its stage-1 settings are the
# default's) and trains its own blender. Re-running the script resumes unfinished variants.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
b2h=.venv/bin/both2hands
stage1=$(.venv/bin/python -c "from both2hands.training import load_train_config as l; print(l('configs/both2hands/default.yaml').stage1.steps)")
$b2h train --config configs/both2hands/default.yaml --output-dir runs/stage1 --stop-after "$stage1" --quiet
runs=(runs/stage2_default runs/stage2_paper_loss runs/stage2_single_step runs/stage2_no_projection)
configs=(configs/both2hands/default.yaml configs/both2hands/ablations/stage2_paper_loss.yaml
         configs/both2hands/ablations/stage2_single_step.yaml
         configs/both2hands/ablations/no_hand_projection.yaml)
for i in 0 1 2 3; do
  run=${runs[$i]}
  if [[ ! -f $run/state/progress.json ]]; then
    rm -rf "$run" && mkdir -p "$run"
    # The sampled branch outputs depend only on stage 1 and the stage-2 sampler settings, which
    # the default and the paper-loss variant share (the run checks the file's key and resamples
    # on a mismatch).
    if [[ $i -eq 1 && -f runs/stage2_default/stage2_inputs.safetensors ]]; then
      cp runs/stage2_default/stage2_inputs.safetensors "$run/"
    fi
  fi
  $b2h train --config "${configs[$i]}" --output-dir "$run" --init-from runs/stage1 --quiet
done
for run in "${runs[@]}"; do
  echo "== $run"
  .venv/bin/python scripts/check_gestures.py --checkpoint "$run/model" --max-clips 100
  $b2h evaluate --checkpoint "$run/model" --data data/synthetic --quick --out "$run/quick.json"
done
