"""The rig: the plant, the actuator, the sensors, disturbances and drawn variations, and the closed loop's step."""
