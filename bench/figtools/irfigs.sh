#!/bin/sh
# Instructions of each run figure (callgrind): Ir(warm-up + figure) - Ir(warm-up).
# irfigs.sh TREE [NAME ...]; PY= the interpreter, RESULT= the pickled run (mkresult.py).
HERE=$(cd "$(dirname "$0")" && pwd); PY=${PY:-python}; RESULT=${RESULT:-/tmp/nominal_result.pkl}
T=$1; shift
OUT=$(mktemp -d /tmp/irfigs.XXXXXX)
run() { PYTHONPATH=$T MPLBACKEND=Agg "$HERE/ir.sh" "$PY" "$HERE/figcpu.py" "$RESULT" "$OUT" "$@" | cut -d' ' -f1; }
run --warm-only >/dev/null  # compiles the tree's bytecode first
w=$(run --warm-only)
echo "warm-up $w G"
for n in ${@:-position attitude errors path2d path3d controls sliding}; do
  a=$(run --only "$n"); echo "$n $(echo "$a - $w" | bc) G"
done
rm -rf "$OUT"
