"""Parameters: the store and protocol encoding (:mod:`.store`), the table (:mod:`.table`),
gain changes in flight (:mod:`.live`); the MAVLink protocol itself is in :mod:`fomav.gcs`."""
