"""vsctl-rig/2: the rig link (protocol, simulated daemon, client)."""
