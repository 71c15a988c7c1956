"""Errors that the CLI reports as one line (exit code 2, no traceback)."""


class ConfigError(ValueError):
    """Bad input: names the parameter, the value given and what is allowed."""

    def __init__(self, param: str, value, allowed: str):
        self.param = param
        self.value = value
        self.allowed = allowed
        super().__init__(f"{param} = {value!r} is not allowed: {allowed}")


class SimulationError(RuntimeError):
    """The simulation cannot continue (e.g. contact-slot overflow, a blow-up).

    ``last_good``: host copies of the state arrays at the start of the chunk in which a
    blow-up was detected (None otherwise); ``step``/``particle``: where it was detected."""

    def __init__(self, message: str, *, last_good: dict | None = None, step: int | None = None,
                 particle: int | None = None):
        super().__init__(message)
        self.last_good = last_good
        self.step = step
        self.particle = particle


class OutputError(RuntimeError):
    """Writing an output failed mid-run (e.g. the disk is full); the message says what is kept and how to
    resume.  The CLI exits with code 4."""
