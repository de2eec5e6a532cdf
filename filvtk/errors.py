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
        what = "" if key is None else f"{key}: " if value is None else \
            f"{key} = {_shown(value)}: "
        super().__init__(f"{where}{what}{message}")

    def __reduce__(self):                     # pickles with its parts (background writer)
        return (type(self), (self.message, self.file, self.key, self.value))


def _shown(value: object) -> str:
    """A value as the scene file spells it where Python's repr would not: a table as an inline
    table ``{a = 1}``, a date or time as TOML's; anything else (numbers, 'strings', lists) as
    its repr (a missing key's None is not shown at all)."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_shown(v)}" for k, v in value.items()) + "}"
    if hasattr(value, "isoformat"):                   # TOML's dates, times and date-times
        return value.isoformat()
    return repr(value)


class UnstableRun(RuntimeError):
    """The run became unstable (exit code 3): names the simulated time and the quantity.

    ``detail`` says what went wrong, ``advice`` what to change when a run goes wrong there (the
    end of the message); a failure of the initial state is reported without the advice, which
    is for a run that was stepping (:meth:`filvtk.simulation.Simulation._start_error`)."""

    def __init__(self, time: float, quantity: str, detail: str = "", advice: str = ""):
        self.time, self.quantity, self.detail, self.advice = time, quantity, detail, advice
        tail = "".join(f": {part}" for part in (detail, advice) if part)
        super().__init__(f"unstable at t = {time:.6g}: {quantity}{tail}")

    def __reduce__(self):
        return (type(self), (self.time, self.quantity, self.detail, self.advice))


class RunEnded(Exception):
    """The physics ended the run early (e.g. the curve shrank to a point): a clean stop, exit 0.

    ``state_valid``: whether the state at ``time`` is accurate enough to be written as a frame.
    """

    def __init__(self, time: float, message: str, state_valid: bool = True):
        self.time, self.state_valid = time, state_valid
        super().__init__(f"t = {time:.6g}: {message}")


class OutputError(OSError):
    """The output could not be written (exit code 4): a full disk, a permission, an I/O error,
    or the background writer process died.

    Constructed like OSError, ``OutputError(errno, strerror, filename)``; ``str(err)`` is the
    one line the CLI prints, "cannot write FILE: ERROR".  :func:`output_error` makes one from
    any exception raised while writing a file.
    """

    def __init__(self, errno: int | None, strerror: str, filename: str | None = None):
        super().__init__(errno, strerror, filename)

    def __reduce__(self):                     # pickles across the background writer's pipe
        return (type(self), (self.errno, self.strerror, self.filename))

    def __str__(self) -> str:
        where = f"cannot write {self.filename}: " if self.filename else ""
        return f"{where}{self.strerror}"


def output_error(err: BaseException, filename: object) -> OutputError:
    """``err`` (an OSError, or a library's error while writing ``filename``) as an OutputError
    naming ``filename`` and the operating system's error ("No space left on device")."""
    import os

    if isinstance(err, OutputError):          # a new one: never raised "from" itself
        return OutputError(err.errno, err.strerror, err.filename or str(filename))
    code = getattr(err, "errno", None)
    text = getattr(err, "strerror", None) or (os.strerror(code) if code else None)
    if not text:                              # e.g. h5py: "... errno = 28, error message = ..."
        import re

        found = re.search(r"errno = (\d+)", str(err))
        code = int(found.group(1)) if found else None
        text = os.strerror(code) if code else f"{type(err).__name__}: {err}".split("\n")[0]
    return OutputError(code, text, str(filename))
