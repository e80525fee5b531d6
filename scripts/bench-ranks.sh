#!/usr/bin/env bash
# Paired timings of one study run three ways on this machine: 1 process x 1 thread, 1 process x
# 2 threads, and `mpirun -np 2` x 1 thread (docs/scaling.md). The three run one after the other
# in each round, the order rotating from round to round, so that a machine that slows down or
# speeds up (a shared virtual machine does) weighs on the three alike; the ratio of each round is
# then a paired figure. Every run writes a fresh directory, and each one's summary.json and
# trials.csv are compared with the first one-process run's (the same bytes, or the script fails).
#
#   bash scripts/bench-ranks.sh BUILD/cli/fotune STUDY.json OUT_DIR [ROUNDS]
#
# Prints, per round, the whole command's wall time (what a user waits for, with mpirun's start
# and Open MPI's MPI_Init and MPI_Finalize) and the study's time (the engine's, from the summary
# line), and their medians with the ratio of 2 ranks to 2 threads.
set -euo pipefail
fotune=$(realpath "$1"); study=$(realpath "$2"); out=$(realpath -m "$3"); rounds=${4:-6}
mkdir -p "$out"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
names=(1x1 1x2 2x1)
commands=("$fotune study $study --threads 1 --quiet --no-plot --out"
          "$fotune study $study --threads 2 --quiet --no-plot --out"
          "mpirun -np 2 $fotune study $study --threads 1 --quiet --no-plot --out")
: > "$out/times.tsv"
for ((round = 1; round <= rounds; ++round)); do
  for ((k = 0; k < 3; ++k)); do
    i=$(( (k + round) % 3 ))
    dir="$out/${names[$i]}-$round"
    rm -rf "$dir"
    start=$(date +%s.%N)
    ${commands[$i]} "$dir" > "$out/${names[$i]}-$round.log"
    end=$(date +%s.%N)
    study_s=$(sed -n 's/.* in \([0-9.]*\) s on .*/\1/p' "$out/${names[$i]}-$round.log")
    printf '%s\t%s\t%s\t%s\n' "$round" "${names[$i]}" "$(echo "$end - $start" | bc)" \
      "$study_s" >> "$out/times.tsv"
    if [[ -d "$out/reference" ]]; then
      cmp -s "$out/reference/summary.json" "$dir/summary.json"
      cmp -s "$out/reference/trials.csv" "$dir/trials.csv"
    else
      cp -r "$dir" "$out/reference"
    fi
  done
done
python3 - "$out/times.tsv" <<'PY'
import statistics, sys
rows = [line.split("\t") for line in open(sys.argv[1]).read().splitlines()]
by = {}
for round_, name, wall, study in rows:
    by.setdefault(int(round_), {})[name] = (float(wall), float(study))
print("round  1x1 wall/study   1x2 wall/study   2x1 wall/study   2x1/1x2 wall  study")
ratios_wall, ratios_study = [], []
for r in sorted(by):
    t = by[r]
    rw, rs = t["2x1"][0] / t["1x2"][0], t["2x1"][1] / t["1x2"][1]
    ratios_wall.append(rw); ratios_study.append(rs)
    print(f"{r:5d}  " + "   ".join(f"{t[n][0]:6.3f} / {t[n][1]:5.2f}" for n in ("1x1", "1x2", "2x1"))
          + f"     {rw:6.3f}     {rs:5.3f}")
med = {n: statistics.median(by[r][n][0] for r in by) for n in ("1x1", "1x2", "2x1")}
print("median wall: " + ", ".join(f"{n} {v:.3f} s" for n, v in med.items()))
print(f"2x1 / 1x2 per round: wall median {statistics.median(ratios_wall):.3f} "
      f"(range {min(ratios_wall):.3f}-{max(ratios_wall):.3f}), study median "
      f"{statistics.median(ratios_study):.3f}")
print(f"1x1 / 1x2 wall median {statistics.median(by[r]['1x1'][0] / by[r]['1x2'][0] for r in by):.3f}")
PY
echo "every run wrote the reference's summary.json and trials.csv"
