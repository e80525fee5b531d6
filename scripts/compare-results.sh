#!/usr/bin/env bash
# Compares two result trees (folders that fotune's studies and tunings write, e.g. the results/ of
# two runs of scripts/main-job.sh) file by file: every *.json and *.csv under either tree (recursively,
# by relative path: summary.json, trials.csv, pareto.csv, best_gains.json, metrics.json, ...), with
# the fields that time a run ignored, so two runs of the same code on the same inputs compare equal.
#
# Ignored: in JSON, every key (at any depth) named in TIMING below; in CSV, every column whose header,
# or its last dotted part (trials.csv flattens results: `metrics.wall_time_s`), is in TIMING. The
# names are those fotune writes (grep wall/_time/elapsed/clock in studies/ tuning/ cli/ sim/):
# wall_time_s (solver, metrics, optimisers, feasibility, study results, best_gains provenance),
# time_s (journal records), created_utc (best_gains provenance stamp), and the generic
# elapsed_s, wall_s, started_at, finished_at, seconds. JSON values are compared parsed (1.0 == 1);
# CSV cells as text. Settings such as max_time_s or log_interval_s are inputs and are compared.
# best_gains.json also records the fotune version and git commit: comparing trees of two commits,
# add --ignore git_commit (and --ignore version).
#
# Prints one line per differing file (with the first difference), one per file in only one tree,
# and a final count; exits 1 if any file differs or (unless --allow-missing) is in only one tree.
# Usage: compare-results.sh [--allow-missing] [--ignore NAME]... A B
set -euo pipefail
allow_missing=0
extra=()
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --allow-missing) allow_missing=1 ;;
    --ignore)
      [ $# -ge 2 ] || { echo "compare-results: --ignore needs a name"; exit 1; }
      extra+=("$2")
      shift
      ;;
    -h | --help)
      sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'
      exit 0
      ;;
    -*) echo "compare-results: unknown option $1"; exit 1 ;;
    *) args+=("$1") ;;
  esac
  shift
done
if [ ${#args[@]} -ne 2 ]; then
  echo "usage: compare-results.sh [--allow-missing] [--ignore NAME]... A B"
  exit 1
fi
for dir in "${args[@]}"; do
  [ -d "$dir" ] || { echo "compare-results: $dir is not a folder"; exit 1; }
done
exec python3 - "$allow_missing" "${args[0]}" "${args[1]}" "${extra[@]}" <<'PY'
import csv
import json
import math
import os
import sys

TIMING = {"wall_time_s", "elapsed_s", "wall_s", "time_s", "started_at", "finished_at", "seconds",
          "created_utc"}
allow_missing = sys.argv[1] == "1"
tree_a, tree_b = sys.argv[2], sys.argv[3]
TIMING.update(sys.argv[4:])


def files(root):
    found = set()
    for folder, dirs, names in os.walk(root):
        dirs.sort()
        for name in names:
            if name.endswith((".json", ".csv")):
                found.add(os.path.relpath(os.path.join(folder, name), root))
    return found


def strip(value):
    if isinstance(value, dict):
        return {k: strip(v) for k, v in value.items() if k not in TIMING}
    if isinstance(value, list):
        return [strip(v) for v in value]
    return value


def same_number(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def first_json_difference(a, b, where="$"):
    """A description of the first difference, or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in list(a) + [k for k in b if k not in a]:
            if key not in b:
                return "%s.%s only in A" % (where, key)
            if key not in a:
                return "%s.%s only in B" % (where, key)
            found = first_json_difference(a[key], b[key], "%s.%s" % (where, key))
            if found:
                return found
        return None
    if isinstance(a, list) and isinstance(b, list):
        for i, (x, y) in enumerate(zip(a, b)):
            found = first_json_difference(x, y, "%s[%d]" % (where, i))
            if found:
                return found
        if len(a) != len(b):
            return "%s: %d items vs %d" % (where, len(a), len(b))
        return None
    if type(a) in (int, float) and type(b) in (int, float):
        return None if same_number(a, b) else "%s: %r vs %r" % (where, a, b)
    return None if a == b else "%s: %s vs %s" % (where, short(a), short(b))


def short(value):
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def compare_json(path_a, path_b):
    with open(path_a) as fa, open(path_b) as fb:
        a = json.load(fa)
        b = json.load(fb)
    return first_json_difference(strip(a), strip(b))


def timing_column(name):
    last = name.rsplit(".", 1)[-1]
    while last.endswith("]") and "[" in last:  # `x.times[3]`: an array's cells
        last = last[:last.rindex("[")]
    return name in TIMING or last in TIMING


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return [], []
    keep = [i for i, name in enumerate(rows[0]) if not timing_column(name)]
    return [rows[0][i] for i in keep], [[row[i] if i < len(row) else None for i in keep] for row in rows[1:]]


def compare_csv(path_a, path_b):
    head_a, rows_a = read_csv(path_a)
    head_b, rows_b = read_csv(path_b)
    if head_a != head_b:
        only_a = [c for c in head_a if c not in head_b]
        only_b = [c for c in head_b if c not in head_a]
        if only_a or only_b:
            return "columns only in A: %s; only in B: %s" % (only_a or "none", only_b or "none")
        return "the same columns in another order"
    for line, (x, y) in enumerate(zip(rows_a, rows_b), 2):
        if x != y:
            for column, u, v in zip(head_a, x, y):
                if u != v:
                    return "line %d, column %s: %s vs %s" % (line, column, short(u), short(v))
            return "line %d: %d cells vs %d" % (line, len(x), len(y))
    if len(rows_a) != len(rows_b):
        return "%d rows vs %d" % (len(rows_a), len(rows_b))
    return None


in_a, in_b = files(tree_a), files(tree_b)
identical = differ = only = 0
for rel in sorted(in_a | in_b):
    if rel not in in_b:
        print("only in %s: %s" % (tree_a, rel))
        only += 1
        continue
    if rel not in in_a:
        print("only in %s: %s" % (tree_b, rel))
        only += 1
        continue
    path_a, path_b = os.path.join(tree_a, rel), os.path.join(tree_b, rel)
    try:
        difference = (compare_json if rel.endswith(".json") else compare_csv)(path_a, path_b)
    except (ValueError, OSError, csv.Error) as e:
        difference = "unreadable: %s" % e
    if difference:
        print("differ: %s (%s)" % (rel, difference))
        differ += 1
    else:
        identical += 1
print("compare-results: %d files identical, %d differ, %d only in one tree" % (identical, differ, only))
sys.exit(1 if differ > 0 or (only > 0 and not allow_missing) else 0)
PY
