"""Exceptions that the CLI turns into one line and an exit code."""

from __future__ import annotations


class SceneError(ValueError):
    """A user mistake in a scene or its inputs (exit code 2).

    Carries the file, the key and the value, and a message saying what is allowed.
    ``str(err)`` is the one line the CLI prints.
    """

    def __init__(self, message: str, file: str | None = None, key: str | None = None,
                 value: object = None):
        self.file, self.key, self.value, self.message = file, key, value, message
        where = f"{file}: " if file else ""
        what = f"{key} = {value!r}: " if key is not None else ""
        super().__init__(f"{where}{what}{message}")


class UnstableRun(RuntimeError):
    """The run became unstable (exit code 3): names the simulated time and the quantity."""

    def __init__(self, time: float, quantity: str, detail: str = ""):
        self.time, self.quantity, self.detail = time, quantity, detail
        tail = f": {detail}" if detail else ""
        super().__init__(f"unstable at t = {time:.6g}: {quantity}{tail}")


class RunEnded(Exception):
    """The physics ended the run early (e.g. the curve shrank to a point): a clean stop, exit 0.

    ``state_valid``: whether the state at ``time`` is accurate enough to be written as a frame.
    """

    def __init__(self, time: float, message: str, state_valid: bool = True):
        self.time, self.state_valid = time, state_valid
        super().__init__(f"t = {time:.6g}: {message}")
