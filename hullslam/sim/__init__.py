"""The simulator: robot kinematics and missions, sensor models, the sonar renderer, scenarios."""
