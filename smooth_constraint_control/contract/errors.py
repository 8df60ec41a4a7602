"""Errors of this package: each names the file, key or frame that was wrong."""


class ModelError(ValueError):
    """The robot model could not be loaded or a name in it does not exist."""


class ConfigError(ValueError):
    """A configuration or scenario file is missing, malformed or inconsistent."""


def require(condition, message: str) -> None:
    """ConfigError(message) unless ``condition``: a config's ``check`` one rule per line."""
    if not condition:
        raise ConfigError(message)
