# C-level declarations of fomav/control/mixer.py for the compiled core (the stack cimports
# Mixer: its mix is a C call); the definitions are in mixer.py.
cimport cython


@cython.final
cdef class MixResult:
    cdef public list motors
    cdef public list omega
    cdef public tuple achieved
    cdef public tuple direction
    cdef public bint sat_roll_pitch
    cdef public bint sat_thrust
    cdef public bint sat_yaw


@cython.final
cdef class Mixer:
    cdef readonly object af
    cdef readonly Py_ssize_t n
    cdef readonly double f_min
    cdef readonly double f_max
    cdef list _a
    cdef list _cols
    cdef tuple _scale
    cdef list _rows
    cdef double _inv_span
    cdef double _inv_b
    cdef double _wmin
    cpdef MixResult mix(self, double thrust, object torque)


cdef MixResult _result(list motors, list omega, tuple achieved, tuple direction,
                       bint sat_roll_pitch, bint sat_thrust, bint sat_yaw)
