# C-level declarations of fomav/estimator/attitude.py for the compiled core
# (fomav/estimator/estimator.py cimports MahonyFilter, so the estimator's step calls its
# update and rates in C); the definitions are in attitude.py.
cimport cython


cpdef tuple quat_to_matrix(q)
cdef (double, double, double, double, double, double, double, double, double) matrix9(
    double w, double x, double y, double z)


@cython.final
cdef class MahonyFilter:
    cdef readonly double g
    cdef public object gains
    cdef readonly double declination
    cdef public tuple q
    cdef public tuple bias
    cdef public tuple a_kin
    cdef public bint initialised
    cdef tuple _gyro_prev
    cdef double _mag_x
    cdef double _mag_y
    cpdef tuple update(self, double dt, gyro, f_body, m_body)
    cpdef tuple rates(self, gyro)
    cdef (double, double, double) _acc_error(
        self, (double, double, double, double, double, double, double, double, double) r,
        f_body)
    cdef (double, double, double) _mag_error(
        self, (double, double, double, double, double, double, double, double, double) r,
        m_body)
