# C-level declarations of sim/model.py for the compiled core (fomav/scenario/inprocess.py
# cimports Quadrotor: its steps and state reads are C calls); definitions in model.py.
cimport cython
from sim.rotors cimport RotorWrench


@cython.final
cdef class Eq49:
    cdef double ax, ay, az, gx, gy, kf, kt, ks, ijx, ijy, ijz, kx, ky, kz, im, g
    cdef bint use_abs
    cdef double d0, d1, d2, d3, d4, d5
    cpdef hold(self, tuple d)
    cpdef (double, double, double, double, double, double) acc(
        self, double vx, double vy, double vz, double phi, double th, double psi,
        double dphi, double dth, double dpsi, (double, double, double, double, double) u)
    cpdef rk4(self, double[::1] s, double h, (double, double, double, double, double) u0,
              (double, double, double, double, double) uh,
              (double, double, double, double, double) ue)


cdef class Quadrotor:
    cdef public object params
    cdef public object nominal
    cdef public tuple disturbance
    cdef public tuple wind
    cdef public tuple efficiency
    cdef public long nan_commands
    cdef public object ground_z
    cdef public bint on_ground
    cdef double[::1] x
    cdef double[::1] _w
    cdef double[::1] _u
    cdef double[::1] _wc
    cdef double[::1] _wh
    cdef object _dead
    cdef RotorWrench _wrench
    cdef Eq49 _c
    cdef double _span
    cdef double _wmin
    cdef bint _lagged
    cdef Py_ssize_t _n
    cdef double _dt
    cdef double _t
    cdef double _t_ref
    cdef long _k
    cdef double _e_half
    cdef double _e_full
    cpdef step(self, double dt, motor_cmd, disturbance)
    cdef (double, double, double, double, double, double) _acc6(self)
    cdef (double, double, double, double, double, double) _free_acc6(self)
    cpdef (double, double, double) specific_force_body(self)
    cpdef bint finite(self)
    cpdef tuple body_rates(self)
