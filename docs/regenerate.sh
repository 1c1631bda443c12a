#!/usr/bin/env bash
# Regenerate every figure and table under docs/ (see docs/README.md).
set -euo pipefail
cd "$(dirname "$0")/.."
python examples/helmholtz_1d.py --out docs --schemes > docs/helmholtz_1d.txt
python examples/patch_test.py --out docs
python examples/stability.py --out docs
python benchmarks/speed_vs_error.py
