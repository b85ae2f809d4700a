"""A simulated robot: torque-driven dynamics published over DDS as joint_states (+ planes)."""
