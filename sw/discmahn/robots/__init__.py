"""Robots in the loop (issue 9): AGVs drawn into the camera frames, found and localised by the
cameras, driven along the planned paths and coordinated many at once."""
