"""Per-function difference of two callgrind outputs (exclusive instructions).

``cgdiff.py BASE.out OTHER.out [N]``: the N functions that grew most from BASE to OTHER.
"""

import re
import subprocess
import sys


def table(path: str) -> dict[str, int]:
    out = subprocess.run(["callgrind_annotate", "--inclusive=no", "--threshold=100", path],
                         capture_output=True, text=True, check=True).stdout
    t: dict[str, int] = {}
    for line in out.splitlines():
        m = re.match(r"\s*([\d,]+)\s+\([^)]*\)\s+(.*)$", line)
        if m and "PROGRAM TOTALS" not in line:
            name = re.sub(r"\s*\[.*\]$", "", m.group(2)).split("/")[-1]
            t[name] = t.get(name, 0) + int(m.group(1).replace(",", ""))
    return t


a, b = table(sys.argv[1]), table(sys.argv[2])
d = {k: b.get(k, 0) - a.get(k, 0) for k in set(a) | set(b)}
total = sum(d.values())
print(f"total difference {total / 1e6:.0f} M")
top = int(sys.argv[3]) if len(sys.argv) > 3 else 40
for k, v in sorted(d.items(), key=lambda kv: -kv[1])[:top]:
    print(f"{v / 1e6:8.1f} M {100 * v / total:5.1f}%  {k[:110]}")
