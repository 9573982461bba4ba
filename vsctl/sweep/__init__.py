"""Many trials at once on Dask: parameter sweeps and batch analysis of logs."""
