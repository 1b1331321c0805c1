"""Consensus weights and checks (weights.py) and the cooperation schemes (cooperation.py)."""

from coopest.consensus.weights import weight_matrix

__all__ = ["weight_matrix"]
