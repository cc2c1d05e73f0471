"""Robots as the robotics world describes them: URDF in (``import-urdf``), calibrated URDF out (``export-urdf``)."""
