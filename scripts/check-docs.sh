#!/usr/bin/env bash
# The documentation is self-contained and its equation index matches the code:
#  (a) README.md and docs/*.md name nothing outside the repository (no `shared/`, no `MODEL.md`);
#  (b) every row of the equation index in docs/model.md, a line of the form
#        | (N) | `path/in/repo` | `Function` | what |
#      names a file that exists, carries the tag as a comment `// (N)` (alone or inside a combined
#      tag such as `// (20)/(25)`) and contains the function's name.
# Prints each problem and exits 1, or prints one line and exits 0. Argument: the source tree
# (default: the repository holding this script).
set -euo pipefail
cd "${1:-$(dirname "$0")/..}"

problems=0
problem() {
  echo "check-docs: $*"
  problems=$((problems + 1))
}

# (a) references to things outside the repository.
docs=(README.md docs/*.md)
for pattern in 'shared/' 'MODEL.md'; do
  while IFS= read -r hit; do
    [ -n "$hit" ] && problem "${hit%%:*}:$(cut -d: -f2 <<<"$hit"): mentions '$pattern' (outside the repository; point to docs/model.md)"
  done < <(grep -nF -- "$pattern" "${docs[@]}" || true)
done

# (b) the equation index of docs/model.md against the code.
index=docs/model.md
[ -f "$index" ] || { echo "check-docs: no $index"; exit 1; }
rows=0
tag_re='\([0-9]+[a-z]?\)'
while IFS= read -r line; do
  rows=$((rows + 1))
  IFS='|' read -r _ tag file function _ <<<"$line"
  tag=$(xargs <<<"$tag")
  file=$(tr -d '`' <<<"$file" | xargs)
  function=$(tr -d '`' <<<"$function" | xargs)
  where="$index: index row $tag"
  if [ -z "$file" ] || [ ! -f "$file" ]; then
    problem "$where names '$file', which is not a file of the repository"
    continue
  fi
  # Every `// (A)/(B)...` chain of the file, split into single tags.
  if ! grep -oE "//[[:space:]]+$tag_re(/$tag_re)*" "$file" | grep -oE "$tag_re" | grep -qxF -- "$tag"; then
    problem "$where: $file has no comment '// $tag'"
  fi
  if [ -z "$function" ]; then
    problem "$where: no function named"
  elif ! grep -qF -- "$function" "$file"; then
    problem "$where: $file has no function '$function'"
  fi
done < <(grep -E "^\| $tag_re \|" "$index")
[ "$rows" -gt 0 ] || problem "$index: no equation index rows ('| (N) | \`file\` | \`function\` | ... |')"

if [ "$problems" -gt 0 ]; then
  echo "check-docs: $problems problem(s)"
  exit 1
fi
echo "check-docs: docs self-contained; all $rows equation-index rows of $index match the code"
