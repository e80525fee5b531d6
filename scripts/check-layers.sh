#!/usr/bin/env bash
# The include direction: cli -> studies -> tuning -> sim -> util, and python -> studies (the Python
# module is a front end beside the CLI: neither includes the other). A file of a layer includes only
# its own layer and those below it; prints every include that points upward and fails if any does.
set -euo pipefail
cd "${1:-$(dirname "$0")/..}"
layers=(util sim tuning studies cli python)
bad=0
for ((i = 0; i < ${#layers[@]}; ++i)); do
  for ((j = i + 1; j < ${#layers[@]}; ++j)); do
    if hits=$(grep -rnE "^#include \"${layers[j]}/" "${layers[i]}" --include='*.h' --include='*.cc'); then
      echo "${layers[i]}/ must not include ${layers[j]}/:"
      echo "$hits"
      bad=1
    fi
  done
done
# The two front ends sit side by side: python/ must not include cli/ either.
if hits=$(grep -rnE '^#include "cli/' python --include='*.h' --include='*.cc'); then
  echo "python/ must not include cli/ (move what both need into a library):"
  echo "$hits"
  bad=1
fi
[ "$bad" -eq 0 ] && echo "layers: every include points down (cli, python -> studies -> tuning -> sim -> util)"
exit "$bad"
