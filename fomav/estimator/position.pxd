# C-level declarations of fomav/estimator/position.py for the compiled core
# (fomav/estimator/estimator.py cimports PositionFilter, so the estimator's step predicts,
# corrects and reads it in C); the definitions are in position.py.
cimport cython


@cython.final
cdef class AxisKF:
    cdef public double p, v, b
    cdef public double P00, P01, P02, P11, P12, P22
    cdef public object noise
    cpdef predict(self, double u, double dt)
    cpdef update_position(self, double z, double var)
    cpdef update_velocity(self, double z, double var)
    cdef void _correct(self, double k0, double k1, double k2, double y, double h0, double h1,
                       double h2)


@cython.final
cdef class PositionFilter:
    cdef public object noise
    cdef readonly tuple axes
    cdef public bint initialised
    cdef public object baro_offset
    cdef AxisKF _x, _y, _z
    cdef object _baro_last
    cdef long _offset_n
    cdef long _seed_left
    cdef long _seed_k
    cpdef predict(self, acc_world, double dt)
    cpdef baro(self, double altitude)
    cdef void _seed_baro(self, double altitude)
    cpdef tuple position(self)
    cpdef tuple velocity(self)
    cpdef tuple bias(self)
