#!/usr/bin/env bash
# Paired timings of two fotune builds on the batch rows of docs/performance.md: 32 scenario
# simulations one at a time (a montecarlo study of 32 samples, 1 thread), the Monte Carlo study
# (robustness_mc, 256 samples, 2 threads) and a 1000-evaluation COBYLA tuning; hyperfine
# alternates the two binaries round by round (--export-json for the CPU times).
#
#   bash scripts/bench-paired.sh OLD/fotune NEW/fotune OUT_DIR [RUNS]
#
# OLD is typically 900131d's build: git worktree add --detach ../old 900131d, then
# cmake -S ../old -B ../old/build -DCMAKE_BUILD_TYPE=Release && cmake --build ../old/build --target fotune.
set -euo pipefail
old=$(realpath "$1"); new=$(realpath "$2"); out=$(realpath -m "$3"); runs=${4:-5}
root=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"
python3 - "$root" "$out" <<'PY'
import json, sys
root, out = sys.argv[1], sys.argv[2]
s = json.load(open(f"{root}/studies/robustness_mc.json"))
s["case"] = f"{root}/studies/cases/paper_chua.json"
s["gains"] = f"{root}/studies/gains/paper.json"
json.dump(s, open(f"{out}/mc256.json", "w"), indent=1)
s["name"] = "mc32"; s["montecarlo"]["samples"] = 32
json.dump(s, open(f"{out}/mc32.json", "w"), indent=1)
PY
tune="tune --case $root/studies/cases/paper_chua.json --gains $root/studies/gains/paper.json \
--space $root/studies/spaces/paper_core.json --max-evals 1000"
cd "$out"
hyperfine -N --runs "$runs" --prepare 'rm -rf o' --export-json mc32.json.timing \
  -n old "$old study mc32.json --out o --threads 1 --quiet --no-plot" \
  -n new "$new study mc32.json --out o --threads 1 --quiet --no-plot"
hyperfine -N --runs "$runs" --prepare 'rm -rf o' --export-json mc256.json.timing \
  -n old "$old study mc256.json --out o --threads 2 --quiet --no-plot" \
  -n new "$new study mc256.json --out o --threads 2 --quiet --no-plot"
hyperfine -N --runs "$(( (runs + 1) / 2 ))" --prepare 'rm -rf o' --export-json tune.json.timing \
  -n old "$old $tune --out o" -n new "$new $tune --out o --no-plot"
for f in mc32 mc256 tune; do
  python3 - "$f.json.timing" <<'PY'
import json, statistics, sys
r = json.load(open(sys.argv[1]))["results"]
row = {x["command"]: x for x in r}
for name in ("old", "new"):
    x = row[name]
    cpu = x["user"] + x["system"]  # hyperfine 1.15: means over the runs
    print(f"{sys.argv[1]:18} {name}: wall median {statistics.median(x['times']):.3f} s, "
          f"cpu mean {cpu:.3f} s")
o, n = row["old"], row["new"]
print(f"{'':18} old/new: wall {statistics.median(o['times'])/statistics.median(n['times']):.2f}x, "
      f"cpu {(o['user'] + o['system']) / (n['user'] + n['system']):.2f}x")
PY
done
