# C-level declarations of fomav/control/stack.py for the compiled core (the in-process
# recorder cimports ControlStack: taking a step's internals is one C call); the definitions
# are in stack.py.
cimport cython

from fomav.control.mixer cimport MixResult, Mixer
from fomav.estimator.rate_derivative cimport RateDerivative


@cython.final
cdef class ControlStack:
    cdef readonly object controller
    cdef readonly object af
    cdef readonly double dt
    cdef readonly Mixer mixer
    cdef readonly RateDerivative derivative
    cdef readonly MixResult last_mix
    cdef object _hooks
    cdef bint _seen
    cdef double _lag
    cdef list _spin
    cdef list _omega
    cdef object _pending
    cdef bint _pending_fill
    cdef double _pending_omega_r
    cdef MixResult _pending_mix
    cdef MixResult _spent
    cdef double _omega_r(self)
    cdef double _prepare(self, object state)
    cdef void _check(self, object cmd, double t)
    cdef void _settle(self)
    cdef void _advance_pending(self)
    cdef void _fill_internals(self)
    cdef MixResult _mix(self, object cmd)
    cdef void _advance(self, MixResult mix)
    cdef (double, double, double, double, double, double, double, double) _mix_internals(
        self, double omega_r)
    cdef void _add_internals(self, object cmd, double omega_r)
    cpdef Py_ssize_t take_internals(self, double[::1] out, Py_ssize_t k)
