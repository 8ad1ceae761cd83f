"""The Panda and FR3 arms: their models (MJCF from published facts) and kinematics."""
