"""Pictures: the robot with its polytopes as PNGs (render) and the README figures (figures)."""
