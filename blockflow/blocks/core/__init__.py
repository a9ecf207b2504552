"""Blocks for any diagram: sources, math, routing, dynamics, trajectories, transitions."""
