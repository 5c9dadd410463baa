"""SUMO simulation: network building, demand, recording scenes (imports libsumo lazily)."""
