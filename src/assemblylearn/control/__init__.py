"""Sensorless Cartesian impedance control: the laws, damping rule and force estimate."""
