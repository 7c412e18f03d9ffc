# C helpers for fomav/fc/flightlog.py (cimported when compiled; nothing to build here): a
# slotted object's field read at its member descriptor's offset, as the descriptor's own
# getter (CPython's PyMember_GetOne) reads an object slot.
from cpython.object cimport PyObject

cdef extern from *:
    """
    #include "structmember.h"
    /* The slot's offset in its objects, or -1 if the descriptor is not an object slot
       that raises AttributeError when unset (T_OBJECT_EX: what __slots__ makes). */
    static CYTHON_INLINE Py_ssize_t fomav_slot_offset(PyObject *d) {
        PyMemberDef *m = ((PyMemberDescrObject *)d)->d_member;
        return m->type == T_OBJECT_EX ? m->offset : -1;
    }
    /* The slot's value, borrowed; NULL when it is unset. */
    static CYTHON_INLINE PyObject *fomav_slot_get(PyObject *obj, Py_ssize_t offset) {
        return *(PyObject **)((char *)obj + offset);
    }
    """
    Py_ssize_t fomav_slot_offset(PyObject *d)
    PyObject *fomav_slot_get(PyObject *obj, Py_ssize_t offset)
