"""Navigation: what the aircraft knows about itself.

* :mod:`~landsim.nav.filter` -- the error-state Kalman filter on filterpy:
  IMU prediction, vision / GNSS / baro updates, gating, delayed measurements;
* :mod:`~landsim.nav.navigator` -- per step, the sensors, vision fixes and
  faults into the filter, and the estimate as the controller's NavState;
* :mod:`~landsim.nav.evaluation` -- judging the navigation against the truth
  (errors, NEES, per-fix records, the dead-reckoning twin); the aircraft's
  own systems never read it.
"""
