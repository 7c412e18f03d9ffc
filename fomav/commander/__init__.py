"""The commander: arming, PX4 modes, smooth references for takeoff/land/goto/RTL/missions,
offboard setpoints (:mod:`.commander`, :mod:`.modes`, :mod:`.trajectory`)."""
