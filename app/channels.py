"""The signal roles of a measurement point, shared by acquisition, storage and the views.

The runner's events key their per-channel quality by these names and the run file stores
one quality dataset per name; the digitizer channel each role is wired to is rig
configuration (``[digitizer]``), not part of the name.
"""

#: The roles of the conditioned signals a point measures (not scope inputs: see above).
SIGNAL_ROLES = ("force", "accel1", "accel2", "drive")
