# C-level declarations of mavshared/frames.py for the compiled core (Cython cimports them,
# so compiled callers skip the Python call); the definitions are in frames.py.
cpdef tuple flip_yz(v)
cpdef (double, double, double) flip3(double x, double y, double z)
cpdef (double, double, double) euler_mav_to_paper(double roll, double pitch, double yaw)
cpdef (double, double, double) euler_paper_to_mav(double phi, double theta, double psi)
cpdef double wrap_pi(double angle)
cpdef (double, double, double, double) euler_to_quat(double roll, double pitch, double yaw)
cpdef (double, double, double) quat_to_euler(q)
cpdef tuple euler_to_matrix(double phi, double theta, double psi)
cpdef (double, double, double, double, double, double, double, double, double) euler_matrix9(
    double phi, double theta, double psi)
cpdef (double, double, double) body_to_world(r, v)
cpdef (double, double, double) world_to_body(r, v)
cpdef (double, double, double) euler_rates_to_body_rates(double phi, double theta, rates)
cpdef (double, double, double) body_rates_to_euler_rates(double phi, double theta, omega)
cdef (double, double, double) rotate(double a0, double a1, double a2, double b0, double b1,
                                     double b2, double c0, double c1, double c2, double x,
                                     double y, double z)
cdef (double, double, double) rotate_t(double a0, double a1, double a2, double b0, double b1,
                                       double b2, double c0, double c1, double c2, double x,
                                       double y, double z)
