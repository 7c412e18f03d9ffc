# C-level declarations of mavshared/scaling.py for the compiled core (Cython cimports them,
# so compiled callers skip the Python call); the definitions are in scaling.py.
cpdef long long clamp_int(double x, long long lo, long long hi) except? -1
cpdef long long deg_to_degE7(double deg) except? -1
cpdef long long m_to_mm(double m) except? -1
cpdef long long rad_to_cdeg_heading(double rad) except? -1
cpdef long long gps_yaw_cdeg(double rad) except? -1
cpdef long long mps_to_cmps_i16(double v) except? -1
cpdef long long mps_to_cmps_u16(double v) except? -1
cpdef long long mps2_to_mG(double a) except? -1
cpdef long long m_to_cm_u16(double m) except? -1
cpdef double pa_to_hpa(double p)
cpdef double hpa_to_pa(double p)
cpdef double kelvin_to_celsius(double t)
