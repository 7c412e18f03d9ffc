#!/bin/sh
# Instructions (callgrind's Ir, PYTHONHASHSEED=0) of one command: ir.sh CMD ARGS...
f=$(mktemp /tmp/cg.XXXXXX)
PYTHONHASHSEED=0 OPENBLAS_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file="$f" "$@" >/dev/null 2>"$f.err"
grep -m1 "^summary:\|^totals:" "$f" | awk '{printf "%.3f G\n", $2/1e9}'
rm -f "$f" "$f.err"
