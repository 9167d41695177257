"""Closed-loop speed control of the drive (issue 13): controller blocks, design rules, the composed loop.

Imports the core and the analyses only.  The public names of its modules are re-exported here
(``from model import control as mc; mc.design(...)``).
"""

from .loop import *  # noqa: F401,F403
from .loop import __all__ as _loop_all

__all__ = list(_loop_all)
