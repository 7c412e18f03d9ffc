#!/bin/sh
# `make test` on fresh clones of the given revisions, one after the other in the order
# given (repeat a revision to interleave): bench/fresh_clones.sh 2f9d6c9 HEAD 2f9d6c9 HEAD
# Prints each revision's exit code, wall seconds and pytest's summary lines. Run with
# PYTHONDONTWRITEBYTECODE unset, as on a machine that writes bytecode: where it is set, a
# tree whose make does not compile its bytecode (2f9d6c9) compiles every module it imports
# anew in every process of its suite.
repo=$(cd "$(dirname "$0")/.." && pwd)
for rev in "$@"; do
  d=$(mktemp -d /tmp/fomav-clone.XXXXXX)
  git clone -q "$repo" "$d/tree" && git -C "$d/tree" checkout -q "$rev" || exit 1
  s=$(date +%s.%N)
  (cd "$d/tree" && env -u PYTHONDONTWRITEBYTECODE make test > "$d/log" 2>&1); rc=$?
  e=$(date +%s.%N)
  echo "$rev rc=$rc wall=$(python3 -c "print(round($e - $s, 1))") s:" \
       "$(grep -E '[0-9]+ (passed|failed)' "$d/log" | tr '\n' ' ')"
  rm -rf "$d"
done
