"""The fields of the slotted dataclasses of :mod:`fomav.control.base`, at C speed.

A step reads ``VehicleState``, ``Reference`` and ``Command`` fields dozens of times
(the controller, the stack, the flight log) and builds a state and a command. Each
attribute read from compiled code is a generic ``getattr`` (type cache, MRO, the
member descriptor's getter: ~130 instructions) and each construction runs the
dataclass's generated ``__init__`` in the interpreter (~1.5 k). :class:`Fields`
does the same through the slots' offsets in the object (:mod:`fomav.control.slots`):
a read is a load, a build an allocation and a store per field. Any other object
(a subclass with its own ``__getattr__``, a duck-typed stand-in, a class that is not
such a dataclass) goes through ``getattr``/``setattr`` and the class's own
constructor, as before; plain Python always does.
"""

from __future__ import annotations

import dataclasses
from types import MemberDescriptorType

import cython

if cython.compiled:  # the slot primitives (borrowed reads, stores, the allocation)
    from cython.cimports.cpython.object import PyObject, PyTypeObject
    from cython.cimports.fomav.control.slots import (
        fomav_slot_get,
        fomav_slot_offset,
        fomav_slot_set,
        fomav_slots_new,
    )

MAX_NAMES = 8


@cython.final
@cython.cclass
class Fields:
    """Reads and sets the named fields of objects: through the member descriptors of their
    type when each name is a plain slot (the dataclasses of :mod:`fomav.control.base`),
    else by ``getattr``/``setattr``; builds a dataclass whose fields are the names, in
    order (:meth:`build`). Compiled, a slot is read and set at its descriptor's offset in
    the object: no attribute lookup and no getter call per field and step."""

    _names: tuple
    _type: object  # the type learnt last
    _slots: list  # its member descriptors, one per name, or None: getattr
    _offsets: cython.Py_ssize_t[8]  # compiled: the slots' offsets (at most 8 names)
    _built: object  # the class build() was checked for
    _buildable: cython.bint  # it can be built from its slots (_check_build)
    _defaults: tuple  # its fields' defaults (dataclasses.MISSING where none)

    def __init__(self, *names: str):
        if len(names) > MAX_NAMES:
            raise ValueError(f"Fields: at most {MAX_NAMES} names")
        self._names = names
        self._type = None
        self._slots = None
        self._built = None
        self._buildable = False
        self._defaults = ()

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def get(self, obj: object, i: cython.Py_ssize_t) -> object:
        """``getattr(obj, names[i])``."""
        if type(obj) is not self._type:
            self._learn(type(obj))
        if self._slots is None:
            return getattr(obj, self._names[i])
        if not cython.compiled:
            return self._slots[i].__get__(obj, self._type)
        p = fomav_slot_get(cython.cast(cython.pointer(PyObject), obj), self._offsets[i])
        if p == cython.NULL:  # unset: the AttributeError the descriptor raises
            return getattr(obj, self._names[i])
        return cython.cast(object, p)

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def set(self, obj: object, i: cython.Py_ssize_t, value: object) -> cython.void:
        """``setattr(obj, names[i], value)``."""
        if type(obj) is not self._type:
            self._learn(type(obj))
        if self._slots is None or not cython.compiled:
            setattr(obj, self._names[i], value)
            return
        fomav_slot_set(cython.cast(cython.pointer(PyObject), obj), self._offsets[i],
                       cython.cast(cython.pointer(PyObject), value))

    @cython.ccall
    @cython.boundscheck(False)
    @cython.wraparound(False)
    def build(self, cls: type, args: tuple) -> object:
        """``cls(*args)``: compiled, for a dataclass whose fields are the names in order and
        whose ``__init__`` only stores them (no ``__post_init__``), its slots are filled
        directly, the missing trailing ones with their defaults."""
        if cls is not self._built:
            self._check_build(cls)
        n: cython.Py_ssize_t = len(args)
        if not cython.compiled or not self._buildable or n > len(self._names):
            return cls(*args)
        i: cython.Py_ssize_t
        for i in range(n, len(self._names)):
            if self._defaults[i] is dataclasses.MISSING:  # cls's own TypeError
                return cls(*args)
        if self._type is not cls:
            self._learn(cls)
        obj = fomav_slots_new(cython.cast(cython.pointer(PyTypeObject), cls))
        p = cython.cast(cython.pointer(PyObject), obj)
        for i in range(len(self._names)):
            v = args[i] if i < n else self._defaults[i]
            fomav_slot_set(p, self._offsets[i], cython.cast(cython.pointer(PyObject), v))
        return obj

    @cython.cfunc
    def _check_build(self, cls: type) -> cython.void:
        """Whether ``cls(*args)`` is its slots filled in order (see :meth:`build`)."""
        self._built = cls
        self._buildable = False
        if not dataclasses.is_dataclass(cls) or hasattr(cls, "__post_init__") \
                or cls.__new__ is not object.__new__ or "__init__" not in vars(cls):
            return
        fields = dataclasses.fields(cls)
        if tuple(f.name for f in fields) != self._names or \
                tuple(vars(cls).get("__slots__", ())) != self._names or \
                any(not f.init for f in fields):
            return
        self._learn(cls)
        if self._slots is None:
            return
        self._defaults = tuple(f.default for f in fields)  # MISSING: none, or a factory's
        self._buildable = True

    @cython.cfunc
    def _learn(self, cls: type) -> cython.void:
        """Whether ``getattr`` on a ``cls`` is its member descriptors' ``__get__`` for every
        name (found along the MRO as ``getattr`` finds them; no ``__getattribute__``,
        ``__getattr__`` or ``__setattr__`` of its own)."""
        self._type = cls
        self._slots = None
        if cls.__getattribute__ is not object.__getattribute__ or hasattr(cls, "__getattr__") \
                or cls.__setattr__ is not object.__setattr__:
            return
        slots: list = []
        j: cython.Py_ssize_t = 0
        for name in self._names:
            d = next((c.__dict__[name] for c in cls.__mro__ if name in c.__dict__), None)
            if type(d) is not MemberDescriptorType:
                return
            if cython.compiled:
                self._offsets[j] = fomav_slot_offset(cython.cast(cython.pointer(PyObject), d))
                if self._offsets[j] < 0:
                    return
            slots.append(d)
            j += 1
        self._slots = slots
