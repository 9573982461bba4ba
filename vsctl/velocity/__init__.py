"""Joint velocity estimation: the rig's causal estimator and offline estimators."""
