#!/usr/bin/env bash
# Trains the model shipped inside the package: writes the synthetic benchmark if it is missing,
# trains configs/both2hands/default.yaml (about an hour on a 2-core CPU, docs/results.md; resumes
# if interrupted), and copies the exported model folder to both2hands/assets/default_model.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup_env.sh"
cd "$root"
# A copy written by another generator version is moved aside and written anew.
written=$(.venv/bin/python -c 'import json
try: print(json.load(open("data/synthetic/manifest.json"))["generator_version"])
except (OSError, ValueError, KeyError): print("none")')
current=$(.venv/bin/python -c 'from both2hands.motion.synthetic import GENERATOR_VERSION; print(GENERATOR_VERSION)')
if [[ "$written" != "$current" ]]; then
  if [[ -e data/synthetic ]]; then
    echo "data/synthetic was written by generator $written, not $current: moving it to data/synthetic_$written"
    rm -rf "data/synthetic_$written"
    mv data/synthetic "data/synthetic_$written"
  fi
  .venv/bin/both2hands data synth --out data/synthetic --clips 4000 --seed 0
fi
.venv/bin/both2hands train --config configs/both2hands/default.yaml
rm -rf both2hands/assets/default_model.tmp
cp -r runs/default/model both2hands/assets/default_model.tmp
rm -rf both2hands/assets/default_model
mv both2hands/assets/default_model.tmp both2hands/assets/default_model
echo "installed the default model in both2hands/assets/default_model"
