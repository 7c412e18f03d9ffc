"""Pixel comparison of two folders of PNG figures: python pixdiff.py OLD NEW."""
import sys
from pathlib import Path
import numpy as np
from PIL import Image
a, b = Path(sys.argv[1]), Path(sys.argv[2])
for f in sorted(a.glob("*.png")):
    x = np.asarray(Image.open(f).convert("RGB")).astype(int)
    g = b / f.name
    if not g.exists():
        print(f"{f.name:18s} missing in {b}"); continue
    y = np.asarray(Image.open(g).convert("RGB")).astype(int)
    if x.shape != y.shape:
        print(f"{f.name:18s} shape {x.shape} vs {y.shape}"); continue
    d = np.abs(x - y).max(axis=2)
    print(f"{f.name:18s} {f.stat().st_size/1e3:6.0f} -> {g.stat().st_size/1e3:6.0f} kB; pixels differing {np.count_nonzero(d):7d} ({np.count_nonzero(d)/d.size:.2%}), by > 64: {np.count_nonzero(d > 64)}")
