# C-level declarations of mavshared/units.py for the compiled core (Cython cimports them,
# so compiled callers skip the Python call); the definitions are in units.py.
cpdef double isa_temperature(double alt_m)
cpdef double isa_pressure(double alt_m)
cpdef double isa_altitude(double p_pa)
