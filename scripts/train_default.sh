#!/usr/bin/env bash
# Trains the model shipped inside the package: writes the synthetic benchmark if it is missing,
# trains configs/both2hands/default.yaml (about an hour on a 2-core CPU, docs/results.md; resumes
# if interrupted), and copies the exported model folder to both2hands/assets/default_model.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup_env.sh"
cd "$root"
if [[ ! -f data/synthetic/manifest.json ]]; then
  .venv/bin/both2hands data synth --out data/synthetic --clips 4000 --seed 0
fi
.venv/bin/both2hands train --config configs/both2hands/default.yaml
rm -rf both2hands/assets/default_model.tmp
cp -r runs/default/model both2hands/assets/default_model.tmp
rm -rf both2hands/assets/default_model
mv both2hands/assets/default_model.tmp both2hands/assets/default_model
echo "installed the default model in both2hands/assets/default_model"
