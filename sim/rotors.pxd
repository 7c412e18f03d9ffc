# C-level declarations of sim/rotors.py for the compiled core (sim/model.py cimports
# RotorWrench, so its three wrenches per RK4 step are C calls); definitions in rotors.py.
cdef class RotorWrench:
    cdef Py_ssize_t n
    cdef double b
    cdef bint scaled
    cdef double[:] cb
    cdef double[:] cy
    cdef double[:] cx
    cdef double[:] cz
    cdef double[:] cg
    cpdef (double, double, double, double, double) of(self, w)
