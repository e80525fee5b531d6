#!/usr/bin/env bash
# The main job: installs the Debian packages, builds `fotune` and runs it, writing under results/.
# Today: the solver verification on both exact problems (results/verify/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh --target fotune
fotune=build/cli/fotune
out=results/verify
mkdir -p "$out"
for method in pi1-explicit pece pi2-implicit; do
  "$fotune" verify --problem relaxation --alpha 0.5 --lambda 1 --T 1 --h 0.01 --method "$method" \
    --refine 5 --csv "$out/relaxation_${method}.csv" | tee "$out/relaxation_${method}.txt"
  "$fotune" verify --problem diethelm --alpha 0.5 --T 1 --h 0.0625 --method "$method" \
    --refine 5 --csv "$out/diethelm_${method}.csv" | tee "$out/diethelm_${method}.txt"
done
echo "main job: results written under $out/"
