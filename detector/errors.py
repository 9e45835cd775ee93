"""Exceptions and warnings raised by the water detector.

Every error a user can cause derives from :class:`ValueError` or
:class:`FileNotFoundError`, so the command line turns it into a one-line
message and exit code 2.
"""

from __future__ import annotations


class DataError(ValueError):
    """An input file exists but its content is unusable (size, layout, format)."""


class MissingFileError(FileNotFoundError):
    """A file named by a dataset, a split list or the command line is absent."""


class ModelFormatError(ValueError):
    """A saved model is not a valid water-detector model of a known version."""


class TrainingDataError(ValueError):
    """The training split cannot train both the water and the not-water model."""


class NoGroundError(ValueError):
    """No usable ground plane in a frame: the plane fit failed or the horizon is off the image."""


class FrameSkippedWarning(UserWarning):
    """A frame was flagged (no usable ground) and left out of training or scoring."""
