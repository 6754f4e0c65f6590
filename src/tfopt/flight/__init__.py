"""Flyability: the vertical profile, the attitude a track needs, and flying plans."""
