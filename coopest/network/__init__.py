"""V2V communication: range graph and fixed topologies (graph.py), DSRC radio (radio.py)."""

from coopest.network.graph import range_graph

__all__ = ["range_graph"]
