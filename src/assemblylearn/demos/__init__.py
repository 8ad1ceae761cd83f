"""Demonstrations: records, HDF5 storage, importers (CSV, ROS 1/2 bags)."""
