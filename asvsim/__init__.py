"""asvsim: a testbed for autonomous surface vehicles that map the geomagnetic field."""

__version__ = "0.1.0"
