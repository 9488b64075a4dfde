"""landsim's version (a foundation module, so that any room can stamp its
outputs with it without importing the package's ``__init__``)."""

__version__ = "0.1.0"
