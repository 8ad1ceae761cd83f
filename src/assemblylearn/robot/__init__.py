"""The Panda arm: its model (MJCF from published facts), kinematics and pose conventions."""
