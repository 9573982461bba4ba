"""vsctl-rig/1: the rig link (protocol, simulated daemon, client)."""
