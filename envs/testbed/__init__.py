"""Our own driving testbed: a straight road, a point-mass ego, scripted road users (the battery)."""
