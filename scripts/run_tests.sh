#!/usr/bin/env bash
# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
#
# make test: pytest over test/ inside the project's environment; non-zero on any failure,
# and on a run that collected no test.
set -o pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
paths=("$ROOT/test")
for a in "$@"; do case "$a" in -*) ;; *) paths=(); break;; esac; done
bash "$ROOT/scripts/with_env.sh" python -m pytest "${paths[@]}" -p no:cacheprovider "$@"
rc=$?
if [ $rc -eq 5 ]; then
  echo "[test] error: no test was collected" >&2
fi
exit $rc
