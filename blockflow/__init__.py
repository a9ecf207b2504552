"""blockflow: a declarative, YAML-configured block-diagram runtime for robot control."""

__version__ = "0.1.0"
