"""Grain models: what disks, spheres and ellipses differ in (issue 25)."""
