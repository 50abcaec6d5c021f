"""exogait: adaptive uphill gait planning for a crutch-assisted lower-limb exoskeleton.

Layers point one way: ``models`` (the science: numpy and MuJoCo, no I/O) <- ``sessions``
(storage) <- ``server`` and ``web`` (interfaces).
"""

__version__ = "0.1.0"
