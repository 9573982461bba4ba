"""Many trials at once, on worker processes or Dask: parameter sweeps, batch analysis of logs,
and the sliding check's what-if trials.

- :mod:`.spec`, :mod:`.runner`, :mod:`.summary` — ``vsctl sweep``: simulated trials over a grid
  of configuration values;
- :mod:`.batch` — ``vsctl batch``: one analysis over many logs;
- :mod:`.sliding_whatif` — the simulated rig built from a log and its what-if toggles;
- :mod:`.sliding_predict` — the γs2 that would make the sliding mode exist, searched over
  what-if trials (``vsctl check-sliding``'s prediction).
"""
