"""The commander: arming, PX4 modes, smooth references for takeoff/land/goto/RTL
(:mod:`.commander`, :mod:`.modes`, :mod:`.trajectory`); its parts: mission execution
(:mod:`.mission`), offboard setpoints (:mod:`.offboard`), the GCS-link and geofence
failsafes (:mod:`.failsafe`)."""
