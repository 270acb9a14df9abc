#!/usr/bin/env bash
# Checks of the house rules that need no build (docs/architecture.md); any hit fails.
#   1. The repository stands alone: no citation of a document it does not have (an
#      internal specification by section number, an issue tracker by number, a folder
#      outside the repository). The model is cited as "model.md §n" (docs/model.md).
#   2. No source file under src/ longer than about 600 lines, and no "../" include.
# Legitimate exceptions are listed, each with its reason, in scripts/lint-allow.txt.
set -uo pipefail
cd "$(dirname "$0")/.."
allow=scripts/lint-allow.txt
failed=0

allowed() {  # KIND PATH: listed in the allowlist?
  grep -qE "^$1 $2( |$)" "$allow"
}

hits=$(git ls-files | grep -v -e '^scripts/lint.sh$' -e "^$allow\$" |
       xargs grep -nE 'SPEC ?[0-9]|[Ii]ssue [0-9]+|\.\./shared|ARCHITECTURE' 2>/dev/null || true)
while IFS= read -r hit; do
  [ -z "$hit" ] && continue
  file=${hit%%:*}
  allowed cite "$file" && continue
  echo "lint: a citation of a document the repository does not have: $hit"
  failed=1
done <<< "$hits"

while read -r lines file; do
  [ "$file" = total ] && continue
  if [ "$lines" -gt 600 ] && ! allowed length "$file"; then
    echo "lint: $file has $lines lines (at most about 600; split it or list it in $allow with a reason)"
    failed=1
  fi
done < <(git ls-files 'src/*.cpp' 'src/*.hpp' | xargs wc -l)

if git ls-files '*.cpp' '*.hpp' | xargs grep -n '#include "\.\./' 2>/dev/null; then
  echo "lint: a \"../\" include (include by module path: \"debunch/<module>/x.hpp\" or \"<module>/x.hpp\")"
  failed=1
fi

[ $failed -eq 0 ] && echo "lint: ok"
exit $failed
