"""sim: the quadrotor simulator process (model eq. 49, motors, sensors, disturbances).

Never imports :mod:`fomav`; it talks to the flight controller over MAVLink only.
"""

import mavshared  # noqa: F401  (chooses compiled or plain core modules)
