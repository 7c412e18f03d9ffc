#!/bin/sh
# Instructions (Ir) of a command under callgrind: ir.sh CMD ARGS...
f=$(mktemp /tmp/cg.XXXXXX)
PYTHONHASHSEED=0 valgrind --tool=callgrind --callgrind-out-file=$f "$@" >/dev/null 2>$f.err
grep -m1 "^summary:\|^totals:" $f | awk '{printf "%.3f G\n", $2/1e9}'
rm -f $f $f.err
