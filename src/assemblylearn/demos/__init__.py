"""Demonstrations: records, HDF5 storage, importers (CSV, ROS bags), a simulated teacher."""
