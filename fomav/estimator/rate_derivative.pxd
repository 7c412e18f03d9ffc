# C-level declarations of fomav/estimator/rate_derivative.py for the compiled core (the
# control stack cimports RateDerivative); the definitions are in rate_derivative.py.
cimport cython


@cython.final
cdef class RateDerivative:
    cdef readonly double dt
    cdef readonly double cutoff_hz
    cdef readonly Py_ssize_t n
    cdef double _a
    cdef list _prev
    cdef list _y
    cpdef tuple step(self, x)
