# C-level declarations of sim/rotors.py for the compiled core (sim/model.py cimports
# RotorWrench, so its three wrenches per RK4 step are C calls); definitions in rotors.py.
cdef class RotorWrench:
    cdef Py_ssize_t n
    cdef double b
    cdef bint scaled
    cdef double cb[16]
    cdef double cy[16]
    cdef double cx[16]
    cdef double cz[16]
    cdef double cg[16]
    cpdef (double, double, double, double, double) of(self, w)
    cdef (double, double, double, double, double) of_speeds(self, double[::1] w)
