# C-level declarations of fomav/estimator/state.py for the compiled core (the estimator
# cimports them: its step's world acceleration and state are C calls); the definitions
# are in state.py.
cpdef tuple world_acc(q, f_body, double g)
cpdef make_state(double t, q, pos, vel, omega, acc)
