#!/usr/bin/env bash
# Trains the shipped bilateral model (configs/bilateral/default.yaml) on data/synthetic's train
# split and copies the exported model folder into bilateral/assets/default_model.
# One CPU thread (the machine is shared).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
if [[ ! -f data/synthetic/manifest.json ]]; then
  both2hands data synth --out data/synthetic --clips 4000 --seed 0
fi
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} MKL_NUM_THREADS=${MKL_NUM_THREADS:-1}
bilateral train --config configs/bilateral/default.yaml --no-resume --quiet
rm -rf bilateral/assets/default_model
mkdir -p bilateral/assets
cp -r runs/bilateral_default/model bilateral/assets/default_model
echo "wrote bilateral/assets/default_model"
