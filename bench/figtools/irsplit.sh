#!/bin/sh
# Instructions of the figure worker's two drawing processes (callgrind; the helper is a
# fork, with its own output file that starts from the worker's count at the fork):
# irsplit.sh TREE; PY= the interpreter, RESULT= the pickled run (mkresult.py). Prints the
# warm-up-only process, then the totals of both; each one's drawing is its total - warm.
HERE=$(cd "$(dirname "$0")" && pwd); PY=${PY:-python}; RESULT=${RESULT:-/tmp/nominal_result.pkl}
T=$1
d=$(mktemp -d /tmp/cgs.XXXXXX)
cg() { PYTHONHASHSEED=0 OPENBLAS_NUM_THREADS=1 PYTHONPATH=$T MPLBACKEND=Agg valgrind --tool=callgrind "$@" >/dev/null 2>"$d/err"; }
PYTHONPATH=$T "$PY" "$HERE/drawsplit.py" "$RESULT" "$d/png" --warm-only  # bytecode compiled
cg --callgrind-out-file="$d/warm" "$PY" "$HERE/drawsplit.py" "$RESULT" "$d/png" --warm-only
cg --callgrind-out-file="$d/out.%p" "$PY" "$HERE/drawsplit.py" "$RESULT" "$d/png"
for f in "$d"/warm "$d"/out.*; do
  grep -m1 "^summary:\|^totals:" "$f" | awk -v f="$(basename "$f")" '{printf "%s %.3f G\n", f, $2/1e9}'
done
rm -rf "$d"
