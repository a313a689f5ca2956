"""Flyalong: simulation of a free-floating space inspection robot."""
