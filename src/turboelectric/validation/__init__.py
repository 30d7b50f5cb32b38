"""Validation against independent models: NASA pyCycle as the steady-state truth model of
the GTF (the role NPSS plays in the paper). Needs the optional extra turboelectric[validate]."""
