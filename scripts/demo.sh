#!/usr/bin/env bash
# Set up, then solve the paper's Fig. 3 example: print its summary and write its figure.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
mkdir -p out
.venv/bin/optivelo example maronski1994-fig3 --plot out/fig3.png --json out/fig3.json
echo "figure written to out/fig3.png, plan to out/fig3.json"
