# C-level declarations of fomav/fractional/operators.py for the compiled core
# (fomav/control/foritsm.py cimports _IntegralHistory, so FORITSM's bank advances its
# memory by one C call a step); the definitions are in operators.py.
cdef class _IntegralHistory:
    cdef double[:, ::1] state
    cdef double[:, ::1] decay
    cdef double[:, ::1] g_prev
    cdef double[:, ::1] g_new
    cdef double[::1] prev
    cdef double[::1] hist
    cdef double[::1] c_prev
    cdef double[::1] c_new
    cpdef take(self, double[:] f, long n)
    cpdef bint take_vector(self, x, long n)
    cpdef affine(self, double[:] gain, double[:] offset)
    cdef void take_affine(self, double[::1] f, long n, double[::1] gain, double[::1] offset)
