# C-level declarations of fomav/control/fields.py for the compiled core (the controller, the
# stack, the estimator's state and the FC's flight log cimport Fields); the definitions are
# in fields.py.
cimport cython


@cython.final
cdef class Fields:
    cdef tuple _names
    cdef object _type
    cdef list _slots
    cdef Py_ssize_t _offsets[8]
    cdef object _built
    cdef bint _buildable
    cdef tuple _defaults
    cpdef object get(self, object obj, Py_ssize_t i)
    cpdef void set(self, object obj, Py_ssize_t i, object value)
    cpdef object build(self, type cls, tuple args)
    cdef void _check_build(self, type cls)
    cdef void _learn(self, type cls)
