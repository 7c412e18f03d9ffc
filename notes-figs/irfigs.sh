#!/bin/sh
# Instructions of each run figure of the nominal run (callgrind): Ir(warm-up + figure) - Ir(warm-up).
# Usage: irfigs.sh TREE [NAMES...]
T=$1; shift
run() { PYTHONPATH=$T MPLBACKEND=Agg /work/wt-figs/notes-figs/ir.sh /work/wt-figs/.venv/bin/python /work/wt-figs/notes-figs/figcpu.py /tmp/nominal_result.pkl /tmp/figout-ir "$@" | cut -d' ' -f1; }
w=$(run --warm-only)
echo "warm-up $w G"
for n in ${@:-position attitude errors path2d path3d controls sliding}; do
  a=$(run --only $n); echo "$n $(echo "$a - $w" | bc) G"
done
