#!/bin/sh
# Interleaved rounds: figcpu.py in tree A then tree B, N times. Usage: figab.sh A B N
A=$1; B=$2; N=${3:-5}
for i in $(seq $N); do
  for T in $A $B; do
    printf '%s ' "$T"; PYTHONPATH=$T MPLBACKEND=Agg /work/wt-figs/.venv/bin/python /work/wt-figs/notes-figs/figcpu.py /tmp/nominal_result.pkl /tmp/figout-$(basename $T)
  done
done
