"""sffaudit: explainable driving-safety review with Safety Force Field and RSS."""

__version__ = "0.1.0"
