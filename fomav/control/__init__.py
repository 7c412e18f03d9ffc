"""Controllers: FORITSM and the baselines, one interface (:mod:`fomav.control.base`)."""
