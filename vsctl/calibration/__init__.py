"""Calibrating the simulated rig to a rig from its own logs (``vsctl calibrate-rig``), and
validating it (``vsctl validate-twin``).

- :mod:`.camera_geometry` — α·l1, α·l2, θ, β from the frames, the latency from the log's times;
- :mod:`.base_params` — the rigid-body base parameters θb from the torques;
- :mod:`.consistent` — a physically consistent arm with those θb;
- :mod:`.values` — a calibrated value with its standard error and status;
- :mod:`.plant_file` — the ``vsctl-plant/1`` file;
- :mod:`.calibrate` — all of it, with the LuGre friction of :mod:`vsctl.analysis.friction`;
- :mod:`.lab_logs` — logs as a lab records them (a plant simulated, the nominal configuration
  logged), for benchmarks, tests and the demo;
- :mod:`.twin_gate` — does a plant predict the lab's logs? (``vsctl validate-twin``: closed-loop
  replays of each log on the plant against their noise floor).
"""
