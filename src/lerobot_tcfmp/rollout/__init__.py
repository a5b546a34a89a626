"""Rolling a checkpoint out in a LeRobot env with LeRobot's own eval code, and recording its episodes."""
