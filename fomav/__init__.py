"""fomav: a MAVLink SITL autopilot bridge flying FORITSM (Labbadi et al. 2023).

The flight-controller side. It never imports :mod:`sim`; the two talk MAVLink.
Only the orchestration layer (:mod:`fomav.cli`, :mod:`fomav.scenario`) starts or
embeds the simulator.
"""

__version__ = "0.1.0"

import mavshared  # noqa: E402,F401  (chooses compiled or plain core modules)
