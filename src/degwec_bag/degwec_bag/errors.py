"""Exceptions of the bag package (pure Python, no rclpy)."""

from __future__ import annotations

__all__ = ["BagError", "BagWriteError", "BagFormatError", "BagDamageWarning"]


class BagError(Exception):
    """Base class: something is wrong with a bag directory or its use."""


class BagWriteError(BagError):
    """Writing failed (unwritable path, disk full ...); the original OSError is the cause."""


class BagFormatError(BagError):
    """A bag is malformed or truncated (the message says which file and what is wrong)."""


class BagDamageWarning(UserWarning):
    """A bag was read past damaged chunks: what it yields lacks their messages (the message
    names the file and the first damaged chunk)."""
