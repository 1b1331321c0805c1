"""SUMO side of coopest, the only package that imports libsumo / traci / sumolib.

- `sumo.SumoSimulation`: the adapter (start, step + bulk read, friction caps and events, ego).
- `demand.write_demand`: traffic generated from the experiment's [fleet] section.
- `nets`: the built-in networks, the run-time ring, the SUMO tools of the pip package.
"""
