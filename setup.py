"""Build of the compiled per-step core (docs/performance.md); everything else is in pyproject.toml.

The modules of ``mavshared.compiled.CORE_MODULES`` are plain, type-annotated
Python that Cython compiles in pure-Python mode. Where no C compiler (or no
Cython) is present the build says so in one line and installs the same
sources as plain Python: fomav works, slower.
"""

import os
import runpy
import sys

from setuptools import setup
from setuptools.command.build_ext import build_ext

CORE = runpy.run_path(os.path.join("mavshared", "compiled.py"))["CORE_MODULES"]
# -O1 builds the core in 60 % of -O2's compiler time; these modules alone run measurably
# more instructions at -O1 (callgrind, a flight in process and one of the pair: +44 %, +84 %,
# +140 %, +344 %), so they keep -O2 (docs/performance.md).
AT_O2 = frozenset(("fomav.fractional.operators", "fomav.control.sliding", "fomav.control.stack",
                   "mavshared.frames"))
NO_COMPILER = ("fomav: no C compiler or Cython here: the per-step core is installed as plain "
               "Python (slower; docs/performance.md)")


def _extensions():
    if os.environ.get("FOMAV_NO_COMPILE", "") not in ("", "0"):
        return []
    try:
        from Cython.Build import cythonize
        from setuptools import Extension
    except ImportError:
        print(NO_COMPILER, file=sys.stderr)
        return []
    exts = [Extension(name, [name.replace(".", "/") + ".py"],
                      # bit-identical to the interpreter at any level: no fused multiply-add
                      # contraction; no debug information (a third of the build time)
                      extra_compile_args=["-O2" if name in AT_O2 else "-O1",
                                          "-ffp-contract=off", "-g0",
                                          # Cython's ctuple returns: false alarms
                                          "-Wno-maybe-uninitialized"])
            for name in CORE]
    # translated on every core too (serially ~19 s of CPU for the whole core)
    return cythonize(exts, language_level=3, quiet=True, nthreads=os.cpu_count() or 1,
                     compiler_directives={"binding": True, "embedsignature": False})


class OptionalBuildExt(build_ext):
    """Compile what can be compiled, on every core; without a compiler, leave the sources."""

    def finalize_options(self):
        super().finalize_options()
        if not self.parallel:
            self.parallel = os.cpu_count() or 1

    def run(self):
        try:
            super().run()
        except Exception as exc:  # noqa: BLE001 (any compiler or platform failure)
            print(f"{NO_COMPILER}: {exc}", file=sys.stderr)

    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as exc:  # noqa: BLE001
            print(f"{NO_COMPILER}: {ext.name}: {exc}", file=sys.stderr)


setup(ext_modules=_extensions(), cmdclass={"build_ext": OptionalBuildExt})
