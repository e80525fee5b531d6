#!/usr/bin/env bash
# The main job: installs the Debian packages, builds `fotune` and runs the paper's case end to
# end, writing everything under results/ (a few minutes on two cores):
#   results/verify/       solver verification against exact solutions (orders tables, CSV)
#   results/paper/free/   the free plant (Figure 1)
#   results/paper/        both filters: nonlinear/, linear/ (trace, metrics, figures 2-6),
#                         comparison.md and comparison.json
#   results/genesio_tesi/ a plant of the user's own (FO Genesio-Tesi, expression reference)
#   results/paper/check.* the stability conditions of the paper's gains, and the search showing
#                         that all of them cannot hold (docs/model.md section 7)
#   results/paper/tune_*/ tunings (COBYLA and Ceres short, CMA-ES longer) at the paper's control
#                         effort (objectives/ise_effort.json) with ab, bb hard: best gains, history,
#                         convergence.png, overlay.png; tuned_*/ the tuned run against the paper's
#   results/<study>/      the shipped studies: robustness Monte Carlo, filter comparison, observer
#                         sweep, multistart tuning
#   results/paper_pareto/ the ISE against max|u| front (NSGA-II, ab and bb hard): pareto.csv,
#                         front/point_K.json, front.png, the hypervolume in summary.json
#   results/paper_robust/ the robust tuning (33 scenarios; provenance.robust.scenario_bound),
#                         results/paper_robust_validation/ paper, nominal and robust gains on 256
#                         fresh samples and results/paper_robust_certificate/ the robust set's
#                         certificate from 400 more, certified_gains.json (docs/tuning.md)
#   results/report.html   all of the above on one self-contained page (fotune report; docs/report.md)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh --main-job
bash scripts/build.sh --target fotune
fotune=build/cli/fotune
case=studies/cases/paper_chua.json
gains=studies/gains/paper.json
space=studies/spaces/paper_core.json

echo "== 1. solver verification"
out=results/verify
mkdir -p "$out"
for method in pi1-explicit pece pi2-implicit; do
  "$fotune" verify --problem relaxation --alpha 0.5 --lambda 1 --T 1 --h 0.01 --method "$method" \
    --refine 5 --csv "$out/relaxation_${method}.csv" | tee "$out/relaxation_${method}.txt"
  "$fotune" verify --problem diethelm --alpha 0.5 --T 1 --h 0.0625 --method "$method" \
    --refine 5 --csv "$out/diethelm_${method}.csv" | tee "$out/diethelm_${method}.txt"
done

echo "== 2. the paper's case: free plant, then both filters"
"$fotune" simulate --case "$case" --out results/paper/free --free --T 100 --plot
"$fotune" simulate --case "$case" --gains "$gains" --out results/paper --filter both --plot
cat results/paper/comparison.md

echo "== 2b. a plant of the user's own: FO Genesio-Tesi tracking the expression reference 0.5 sin(t)"
"$fotune" simulate --case studies/cases/genesio_tesi.json --gains "$gains" \
  --out results/genesio_tesi --plot

echo "== 3. stability conditions of the paper's gains (exit 1 expected: they do not hold)"
"$fotune" check --gains "$gains" | tee results/paper/check.txt || true
"$fotune" check --gains "$gains" --json > results/paper/check.json || true
"$fotune" check --search --gains "$gains" --space "$space" --conditions all \
  --out results/paper/search_all | tee results/paper/search_all.txt || true
"$fotune" check --search --gains "$gains" --space "$space" --conditions ab,bb \
  --out results/paper/search_ab_bb | tee results/paper/search_ab_bb.txt

echo "== 4. short tunings at the paper's effort (max|u| <= 85, tv_u <= 3000), ab and bb hard"
effort=studies/objectives/ise_effort.json
rm -rf results/paper/tune_nlopt results/paper/tune_ceres results/paper/tuned_nlopt  # fresh runs
"$fotune" tune --case "$case" --gains "$gains" --space "$space" \
  --objective "$effort" --optimizer nlopt:LN_COBYLA --conditions ab,bb \
  --constraint-mode hard --max-evals 150 --out results/paper/tune_nlopt ||
  echo "tune_nlopt: exit $? (verdict in results/paper/tune_nlopt/summary.json)"
# Ceres takes the conditions and limits as penalty residuals; its verdict judges them as hard and
# is infeasible (exit 1) when one still fails at its best point: said, and the job goes on.
"$fotune" tune --case "$case" --gains "$gains" --space "$space" \
  --objective "$effort" --optimizer ceres --conditions ab,bb \
  --max-evals 150 --out results/paper/tune_ceres ||
  echo "tune_ceres: exit $? (verdict in results/paper/tune_ceres/summary.json)"
"$fotune" simulate --case "$case" --gains results/paper/tune_nlopt/best_gains.json \
  --compare-with "$gains" --out results/paper/tuned_nlopt --plot
# The single tuning to use: pagmo2's CMA-ES (population 16, 2500 simulations, about 30 s on two
# cores) reaches a lower ISE at the same effort than COBYLA's short run above (docs/tuning.md).
rm -rf results/paper/tune_cmaes results/paper/tuned_cmaes
"$fotune" tune --case "$case" --gains "$gains" --space "$space" \
  --objective "$effort" --optimizer pagmo:cmaes --population 16 --seed 2 --conditions ab,bb \
  --constraint-mode hard --max-evals 2500 --out results/paper/tune_cmaes ||
  echo "tune_cmaes: exit $? (verdict in results/paper/tune_cmaes/summary.json)"
"$fotune" simulate --case "$case" --gains results/paper/tune_cmaes/best_gains.json \
  --compare-with "$gains" --out results/paper/tuned_cmaes --plot

echo "== 5. studies (parallel on every core, deterministic, journalled)"
for study in robustness_mc filter_comparison sweep_observer paper_multistart; do
  rm -rf "results/${study}"  # a fresh run each time (use --resume to continue a study instead)
  "$fotune" study "studies/${study}.json" --out "results/${study}"
done
echo "== 6. the ISE against max|u| Pareto front (NSGA-II, 4000 simulations)"
rm -rf results/paper_pareto
"$fotune" study studies/paper_pareto.json --out results/paper_pareto --quiet
echo "== 7. robust tuning over 33 scenarios, validated on 256 fresh samples, certified on 400"
# paper_robust_certificate: 400 draws of the verification stream (never a design scenario) give
# the robust set's Wilson and Clopper-Pearson 95% lower bounds and certified_gains.json; its
# summary lines print them with the design's scenario bound (docs/tuning.md).
for study in paper_robust paper_robust_validation paper_robust_certificate; do
  rm -rf "results/${study}"
  "$fotune" study "studies/${study}.json" --out "results/${study}"
done
echo "== 8. the report: every result above on one page (docs/report.md)"
"$fotune" report results
echo "main job: results written under results/ (open results/report.html)"
