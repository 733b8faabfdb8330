"""Figures and the meshcat HTML replay."""
