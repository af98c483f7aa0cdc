"""``python -m ephem_bringup.sweep``: the ``sweep`` command."""

from ephem_bringup.sweep.cli import entry_point

entry_point()
