"""Many trials at once, on worker processes or Dask: parameter sweeps (``vsctl sweep``:
:mod:`.spec`, :mod:`.runner`, :mod:`.summary`), one analysis over many logs (``vsctl batch``:
:mod:`.batch`), and the sliding check's what-if trials (:mod:`.sliding_whatif`,
:mod:`.sliding_predict`).
"""
