#!/bin/sh
# Instructions of the worker's two drawing processes (callgrind; the helper is a fork, its
# own output file): irsplit.sh TREE. Prints the warm-up-only process and both totals.
T=$1
d=$(mktemp -d /tmp/cgs.XXXXXX)
PYTHONHASHSEED=0 PYTHONPATH=$T MPLBACKEND=Agg valgrind --tool=callgrind --callgrind-out-file=$d/out.%p /work/wt-figs/.venv/bin/python /work/wt-figs/notes-figs/drawsplit.py /tmp/nominal_result.pkl /tmp/irsplit-out > /dev/null 2>$d/err
PYTHONHASHSEED=0 PYTHONPATH=$T MPLBACKEND=Agg valgrind --tool=callgrind --callgrind-out-file=$d/warm /work/wt-figs/.venv/bin/python /work/wt-figs/notes-figs/drawsplit.py /tmp/nominal_result.pkl /tmp/irsplit-out --warm-only > /dev/null 2>$d/err
for f in $d/warm $d/out.*; do grep -m1 "^summary:\|^totals:" $f | awk -v f=$(basename $f) '{printf "%s %.3f G\n", f, $2/1e9}'; done
rm -rf $d
