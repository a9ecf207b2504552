"""Defines no block."""
VALUE = 1
