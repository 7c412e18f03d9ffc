# C-level declarations of fomav/estimator/estimator.py for the compiled core
# (fomav/fc/sources.py cimports Estimator, so the FC's sensor step and state read are C
# calls); the definitions are in estimator.py.
cimport cython

from fomav.estimator.attitude cimport MahonyFilter
from fomav.estimator.position cimport PositionFilter


@cython.final
cdef class Estimator:
    cdef readonly double g
    cdef readonly MahonyFilter attitude
    cdef readonly PositionFilter position
    cdef readonly double kin_tau
    cdef readonly object t
    cdef tuple _omega
    cdef tuple _acc
    cdef object _gps_prev
    cdef tuple _a_kin
    cdef tuple _gyro
    cdef tuple _acc_world
    cpdef sensor(self, double t, gyro, f_body, mag, baro_alt, double dt_nominal)
    cpdef bint gps_lost(self, double t)
    cpdef state(self)
