"""The world the aircraft flies in: JSBSim's flight dynamics
(:mod:`~landsim.world.dynamics`, the only module that talks to JSBSim), the
geodesy of the runway frame (:mod:`~landsim.world.geodesy`) and the wind
(:mod:`~landsim.world.wind`). Everything here is truth; nothing here knows
about sensors or estimates.
"""
