"""The arm simulated in MuJoCo behind the `Backend` protocol (`backend.MujocoBackend`)."""
