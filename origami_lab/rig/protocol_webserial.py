"""``webserial://`` for pyserial: the board on the student's laptop, through the notebook page.

The URL handler lives in :mod:`origami_lab.rig.webserial`; this module only gives pyserial
the ``protocol_<scheme>`` name it looks for in ``serial.protocol_handler_packages``.
"""

from origami_lab.rig.webserial import Serial

__all__ = ["Serial"]
