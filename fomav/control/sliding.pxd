# C-level declarations of fomav/control/sliding.py for the compiled core
# (fomav/control/foritsm.py cimports CascadedSlidingMode, so FORITSM is a compiled
# subclass whose hooks are C calls); the definitions are in sliding.py.
cdef class DriftModel:
    cdef double kx, ky, kz, jx, jy, jz, cyz, czx, cxy, gx, gy, cp, ct, cs
    cdef bint use_abs
    cpdef (double, double, double, double, double, double) terms(
        self, double vx, double vy, double vz, double dp, double dt_, double ds, double omega_r)

cdef class CommandFilter:
    cdef readonly double omega
    cdef readonly double zeta
    cdef readonly double dt
    cdef readonly Py_ssize_t n
    cdef public list x
    cdef public list v
    cdef public list u
    cdef double _a11, _a12, _a21, _a22, _b1, _b2
    cpdef (double, double, double) output(self, Py_ssize_t i)
    cpdef push(self, values)
    cdef void _push_one(self, Py_ssize_t i, double u)

cdef double direction(object x) except? -1

cdef class CascadedSlidingMode:
    cdef public object af
    cdef public object gains
    cdef public double dt
    cdef public list k1
    cdef public list k2
    cdef public list mu1
    cdef public list mu2
    cdef public list eps
    cdef public double tilt_max
    cdef public double thrust_min
    cdef public double thrust_max
    cdef public tuple tau_max
    cdef public tuple J
    cdef public CommandFilter cmd_filter
    cdef public object attitude_target
    cdef public long _k
    cdef public list sat
    cdef public list mixer_sat
    cdef DriftModel _drift
    cdef double _g, _mass
    cdef double _k1[6]
    cdef double _k2[6]
    cdef double _mu1[6]
    cdef double _mu2[6]
    cdef double _eps[6]
    cdef double _sl1[6]
    cdef double _sl2[6]
    # the last step's internals, kept in C until fill_internals() (update_deferred)
    cdef double _ie[6]
    cdef double _ide[6]
    cdef double _is[6]
    cdef double _isig[6]
    cdef double _iu0[6]
    cdef double _iu1[6]
    cdef double _iu[6]
    cdef list _isat
    cdef double _isat_thrust
    cdef dict _pending
    cdef tuple _inames
    cdef dict _itemplate
    cdef double[::1] _ibuf
    cpdef _step(self, object state, object ref, bint defer)
    cpdef Py_ssize_t take_internals(self, double[::1] out, Py_ssize_t k)
    cpdef fill_internals(self)
    cpdef _reset_operators(self)
    cpdef list _integral(self, list s, list sat)
    cpdef list _switching(self, list sigma, list sat)
    cdef void _integral_into(self, double *s, list sat, double *out)
    cdef void _switching_into(self, double *sigma, list sat, double *out)
    cpdef tuple _own_internal_names(self)
    cpdef Py_ssize_t _take_own_internals(self, double[::1] out, Py_ssize_t k)
    cpdef _add_internals(self, dict internals)
    cpdef (double, double, double, double, double, double) drift(
        self, tuple vel, tuple rates, double omega_r)
    cpdef list _sat_directions(self)
