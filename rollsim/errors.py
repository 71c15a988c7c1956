"""Errors that the CLI reports as one line (exit code 2, no traceback)."""


class ConfigError(ValueError):
    """Bad input: names the parameter, the value given and what is allowed."""

    def __init__(self, param: str, value, allowed: str):
        self.param = param
        self.value = value
        self.allowed = allowed
        super().__init__(f"{param} = {value!r} is not allowed: {allowed}")


class SimulationError(RuntimeError):
    """The simulation cannot continue (e.g. contact-slot overflow)."""
