#!/usr/bin/env bash
# Set up .venv with the docs extra, then build the documentation into docs/_build/html
# with warnings as errors. The examples of docs/examples/ run during the build.
# Extra arguments go to sphinx-build (e.g. -E to rebuild everything).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh docs
MPLBACKEND=Agg .venv/bin/python -m sphinx -W --keep-going -b html "$@" docs docs/_build/html
echo "documentation: docs/_build/html/index.html"
