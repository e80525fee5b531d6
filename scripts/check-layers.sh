#!/usr/bin/env bash
# The include direction: cli -> studies -> tuning -> sim -> util, and python -> studies (the Python
# module is a front end beside the CLI: neither includes the other). A file of a layer includes only
# its own layer and those below it; prints every include that points upward and fails if any does.
#
# The same holds inside the layers that have sub-folders (each chain below is listed bottom first):
#   sim:     sim/fde (the solvers) -> sim/model (the systems) -> sim/io (reading/writing them)
#   studies: studies/engine (running and journalling trials) -> studies/remote (the remote-worker
#            protocol over a transport) -> studies/kinds (the study kinds)
#   tuning:  tuning/internal (private headers) -> tuning/pagmo (the dlopen'd module that
#            implements tuning/internal/pagmo_module.h); tuning/'s own files sit beside both
#            (they include tuning/internal/, and tuning/internal/difference_evaluator.h includes
#            tuning/ceres_backend.h), so there is no order between them.
# And tuning/internal/ is private to tuning/: no file outside tuning/ may include it.
set -euo pipefail
cd "${1:-$(dirname "$0")/..}"
# One table drives every order check: each entry is a chain of folders, lowest first; a file of a
# folder must not include any folder after it in the same chain.
chains=(
  "util sim tuning studies cli python"
  "sim/fde sim/model sim/io"
  "studies/engine studies/remote studies/kinds"
  "tuning/internal tuning/pagmo"
)
bad=0
for chain in "${chains[@]}"; do
  read -ra layers <<<"$chain"
  for ((i = 0; i < ${#layers[@]}; ++i)); do
    [ -d "${layers[i]}" ] || { echo "check-layers: no folder ${layers[i]}/ (update the table)"; bad=1; continue; }
    for ((j = i + 1; j < ${#layers[@]}; ++j)); do
      if hits=$(grep -rnE "^#include \"${layers[j]}/" "${layers[i]}" --include='*.h' --include='*.cc'); then
        echo "${layers[i]}/ must not include ${layers[j]}/:"
        echo "$hits"
        bad=1
      fi
    done
  done
done
# The two front ends sit side by side: python/ must not include cli/ either.
if hits=$(grep -rnE '^#include "cli/' python --include='*.h' --include='*.cc'); then
  echo "python/ must not include cli/ (move what both need into a library):"
  echo "$hits"
  bad=1
fi
# Private folders: "folder owner" means only files under owner/ may include folder/.
private=("tuning/internal tuning")
for entry in "${private[@]}"; do
  read -r folder owner <<<"$entry"
  for dir in */; do
    dir=${dir%/}
    case "$dir" in "$owner" | build*) continue ;; esac
    if hits=$(grep -rnE "^#include \"${folder}/" "$dir" --include='*.h' --include='*.cc'); then
      echo "${folder}/ is private to ${owner}/: ${dir}/ must not include it:"
      echo "$hits"
      bad=1
    fi
  done
done
[ "$bad" -eq 0 ] && echo "layers: every include points down (cli, python -> studies -> tuning -> sim -> util;" \
  "sim/fde -> sim/model -> sim/io; studies/engine -> studies/remote -> studies/kinds; tuning/internal -> tuning/pagmo;" \
  "tuning/internal private to tuning/)"
exit "$bad"
