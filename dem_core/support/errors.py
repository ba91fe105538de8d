"""The core's input error, shared by the configuration and the checks that read it."""

from __future__ import annotations


class ConfigError(ValueError):
    """Invalid configuration: the message names the field (dotted path) and the accepted range."""


__all__ = ["ConfigError"]
