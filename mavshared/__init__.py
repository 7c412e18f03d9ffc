"""Shared by both sides, and kept tiny: frames, MAVLink scalings, the hot-message codec.

Importing it installs the finder that chooses between a core module's compiled
extension and its source (:mod:`mavshared.compiled`); both sides import this
package before any core module.
"""

from mavshared import compiled as _compiled

_compiled.install()
