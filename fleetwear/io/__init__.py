"""Readers of user files (field measurements); every problem raises UserInputError."""
from .field import FIELD_COLUMNS, read_field_cases

__all__ = ["FIELD_COLUMNS", "read_field_cases"]
