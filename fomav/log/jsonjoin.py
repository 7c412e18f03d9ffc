"""A JSON object of numbers from a fixed key template and orjson's encoding of its values.

Why: ``/fc/control`` is built at every control step (~70 numbers: thrust, torque,
attitude target and the controller's internals, always the same keys). One
``orjson.dumps`` of the values as a flat array and one typed copy loop cost about
a third of building a dict and encoding it (the keys are encoded once, here),
with the same bytes: each number is orjson's own text, and the template is the
object orjson writes around them. Compiled with the per-step core
(``mavshared.compiled``); as plain Python it gives the same bytes, slower.
"""

from __future__ import annotations

from array import array
from collections.abc import Sequence

import cython
import orjson


@cython.final
@cython.cclass
class Template:
    """The text between the numbers of an object: ``{"a":`` N ``,"b":[`` N ``,`` N ... ``}``.

    ``fields``: (key, width) in order, width 0 a number, n > 0 an array of n numbers."""

    text = cython.declare(bytes, visibility="readonly")  # the pieces, one after another
    ends = cython.declare(object, visibility="readonly")  # array('q'): where each piece ends
    count = cython.declare(cython.Py_ssize_t, visibility="readonly")  # numbers it takes

    def __init__(self, fields: Sequence[tuple[str, int]]):
        pieces: list[bytes] = []
        before = b"{"  # what comes before the next key
        for key, width in fields:
            pieces.append(before + orjson.dumps(key) + (b":[" if width else b":"))
            pieces.extend([b","] * (width - 1))
            before = b"]," if width else b","
        if not pieces:
            raise ValueError("Template: no numbers")
        pieces.append(before[:-1] + b"}")
        self.text = b"".join(pieces)
        ends = array("q")
        end = 0
        for p in pieces:
            end += len(p)
            ends.append(end)
        self.ends = ends
        self.count = len(pieces) - 1

    @cython.boundscheck(False)
    @cython.wraparound(False)
    def fill(self, flat: bytes) -> bytes:
        """The object whose numbers are ``flat`` (``orjson.dumps`` of a flat tuple of
        :attr:`count` floats): each number copied between the template's pieces."""
        n: cython.Py_ssize_t = len(flat)
        size: cython.Py_ssize_t = n - 1 + len(self.text) - self.count  # less [ ] and commas
        if size < len(self.text):
            raise ValueError(f"Template.fill: not a flat array of {self.count} numbers")
        out = bytearray(size)
        dst: cython.uchar[::1] = out
        src: cython.const[cython.uchar][::1] = flat
        tpl: cython.const[cython.uchar][::1] = self.text
        ends: cython.longlong[::1] = self.ends
        k: cython.Py_ssize_t = 0
        i: cython.Py_ssize_t = 1  # past the array's "["
        t: cython.Py_ssize_t = 0
        j: cython.Py_ssize_t
        c: cython.uchar
        for j in range(self.count + 1):
            while t < ends[j]:  # the piece before number j (the closing one last)
                dst[k] = tpl[t]
                k += 1
                t += 1
            if j == self.count:
                break
            while i < n:  # number j, to its "," or the array's "]"
                c = src[i]
                i += 1
                if c == 44 or c == 93:
                    break
                dst[k] = c
                k += 1
        if k != len(out) or i != n:
            raise ValueError(f"Template.fill: not a flat array of {self.count} numbers")
        return bytes(out)
