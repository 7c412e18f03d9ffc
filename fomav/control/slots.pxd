# C helpers for fomav/control/fields.py (cimported when compiled; nothing to build here): a
# slotted object's field read and set at its member descriptor's offset, as the descriptor's
# own getter and setter (CPython's PyMember_GetOne, PyMember_SetOne) do for an object slot,
# and a new object with its slots unset, as object.__new__ allocates it.
from cpython.object cimport PyObject, PyTypeObject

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
    /* The slot set to v (a new reference to it), what it held released. */
    static CYTHON_INLINE void fomav_slot_set(PyObject *obj, Py_ssize_t offset, PyObject *v) {
        PyObject **p = (PyObject **)((char *)obj + offset);
        PyObject *old = *p;
        Py_INCREF(v);
        *p = v;
        Py_XDECREF(old);
    }
    /* A new object of type t, every slot unset: object.__new__'s allocation. */
    static CYTHON_INLINE PyObject *fomav_slots_new(PyTypeObject *t) {
        return t->tp_alloc(t, 0);
    }
    """
    Py_ssize_t fomav_slot_offset(PyObject *d)
    PyObject *fomav_slot_get(PyObject *obj, Py_ssize_t offset)
    void fomav_slot_set(PyObject *obj, Py_ssize_t offset, PyObject *v)
    object fomav_slots_new(PyTypeObject *t)
