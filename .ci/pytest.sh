#!/usr/bin/env bash
# Run the whole test suite with the given Python; a run that collects no test fails.
set -uo pipefail
py=${1:?usage: pytest.sh PYTHON}
"$py" -m pytest -q -p no:cacheprovider tests
rc=$?
if [ "$rc" -eq 5 ]; then
  echo "pytest collected no tests: that is a failure" >&2
  exit 1
fi
exit "$rc"
