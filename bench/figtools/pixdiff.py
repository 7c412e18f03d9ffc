"""Pixels differing between two folders of PNG figures: ``pixdiff.py OLD NEW``."""

import sys
from pathlib import Path

import numpy as np
from PIL import Image


def pixels(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB")).astype(int)


old, new = Path(sys.argv[1]), Path(sys.argv[2])
for f in sorted(old.glob("*.png")):
    g = new / f.name
    if not g.exists():
        print(f"{f.name:18s} missing in {new}")
        continue
    x, y = pixels(f), pixels(g)
    if x.shape != y.shape:
        print(f"{f.name:18s} shape {x.shape} against {y.shape}")
        continue
    d = np.abs(x - y).max(axis=2)
    n = np.count_nonzero(d)
    print(f"{f.name:18s} {f.stat().st_size / 1e3:6.0f} -> {g.stat().st_size / 1e3:6.0f} kB; "
          f"pixels differing {n:7d} ({n / d.size:.2%}), by > 64: {np.count_nonzero(d > 64)}")
