"""The built-in simulated rig."""
