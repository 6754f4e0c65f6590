"""What users fly and look at: figures, animations, mission and GIS files (no command line)."""
