"""``stiffness``: the support stiffness curves against the fits."""
