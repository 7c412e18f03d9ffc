# C-level declarations of fomav/scenario/result.py for the compiled core (the in-process
# loop cimports RunRecorder: a row is one C call); definitions in result.py.
cimport cython

from fomav.control.stack cimport ControlStack


@cython.final
cdef class RunRecorder:
    cdef public object internal_names
    cdef object _data
    cdef object _internal
    cdef double[::1] _data_view
    cdef double[::1] _internal_view
    cdef Py_ssize_t _rows
    cdef Py_ssize_t _cap
    cdef Py_ssize_t _iw
    cdef Py_ssize_t _first
    cpdef add(self, double t, pos, vel, euler, euler_rate, ref, att_target, double thrust,
              torque, motor_cmd, disturbance, internals)
    cpdef add_taken(self, double t, pos, vel, euler, euler_rate, ref, att_target,
                    double thrust, torque, motor_cmd, disturbance, ControlStack stack)
    cdef void _name_internals(self, list names)
    cdef Py_ssize_t _row(self, double t, pos, vel, euler, euler_rate, ref, att_target,
                         double thrust, torque, motor_cmd, disturbance)
    cdef void _grow(self)
