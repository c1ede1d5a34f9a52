"""Units and tolerances shared by the fabrication modules."""

MM = 1e-3  # metres per millimetre

_EPS = 1e-9  # [m] coordinate tolerance for merging pattern segments
