#!/usr/bin/env bash
# Regenerate the figures and tables under docs/ that docs/figures.md lists as
# written by this script; figures.md gives the separate, longer commands (the
# Taylor bar study, the 80 x 60 forging) and the files no command writes.
#
#   bash docs/regenerate.sh [DIR]
#
# DIR: where the files go (default docs; another folder to compare with docs/).
# Run from anywhere; the examples' XDMF series go to a scratch folder, removed
# at the end.  Each step prints its wall time.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out=docs  # relative to $root, as the files and helmholtz_1d.txt name it
json=benchmarks/results/speed_vs_error.json
if [ $# -ge 1 ]; then
    mkdir -p "$1"
    dir="$(cd "$1" && pwd)"
    if [ "$dir" != "$root/docs" ]; then
        out=$dir
        json="$out/speed_vs_error.json"
    fi
fi
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
cd "$root"

step() {  # step NAME COMMAND...: run it, then print its wall time
    local name=$1 t0=$SECONDS
    shift
    "$@"
    echo "regenerate.sh: $name took $((SECONDS - t0)) s" >&2
}

helmholtz() {
    python examples/helmholtz_1d.py --out "$out" --schemes > "$out/helmholtz_1d.txt"
}
in_scratch() {  # in_scratch NAME SCRIPT [ARGS...]: run it in $scratch/NAME (--out .)
    local dir="$scratch/$1" script="$root/$2"
    shift 2
    mkdir -p "$dir"
    (cd "$dir" && python "$script" --out . "$@")
}
wave_bar() {
    in_scratch wave examples/wave_bar.py
    cp "$scratch/wave/wave_bar.png" "$out/"
}
plate_impact() {
    in_scratch impact examples/plate_impact.py
    cp "$scratch/impact/plate_impact.png" "$out/"
}
forging() {
    in_scratch forging examples/forging.py
    cp "$scratch"/forging/forging.json "$scratch"/forging/forging_{meshes,plastic_strain,progress,zoom,force,distortion}.png "$out/"
}

dynamics() {  # reads the forging.json just written, docs/taylor_bar.json, docs/forging_80.json
    local dir="$scratch/dynamics"
    mkdir -p "$dir"
    cp docs/taylor_bar.json docs/forging_80.json "$out/forging.json" "$dir/"
    python benchmarks/dynamics_speed_vs_error.py --docs "$dir"
    cp "$dir"/dynamics_speed_vs_error.{md,png} "$out/"
}

step helmholtz_1d helmholtz
step patch_test python examples/patch_test.py --out "$out"
step stability python examples/stability.py --out "$out"
step speed_vs_error python benchmarks/speed_vs_error.py --docs "$out" --json "$json"
step wave_bar wave_bar
step plate_impact plate_impact
step forging forging
step dynamics_speed_vs_error dynamics
echo "regenerate.sh: all done in $SECONDS s" >&2
