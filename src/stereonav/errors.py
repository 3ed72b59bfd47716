"""Errors the command line reports as one clear line (no traceback)."""


class StereoNavError(Exception):
    """Base class: a problem with the user's input or environment, described in the message."""


class UnknownSceneError(StereoNavError, KeyError):
    def __str__(self) -> str:  # KeyError quotes its message; we want it plain
        return str(self.args[0]) if self.args else ""


class RenderBackendError(StereoNavError, RuntimeError):
    pass


class DatasetError(StereoNavError, ValueError):
    pass


class CheckpointError(StereoNavError, ValueError):
    pass


class ConfigError(StereoNavError, ValueError):
    """A setting out of its range (a count below 1, say), refused before anything is written."""


class CalibrationError(StereoNavError, ValueError):
    """A camera calibration that cannot be read, or images the model cannot take as they are."""
