"""The package's exceptions: one root, :class:`PumaIsmcError`, so that callers can catch every
error this harness raises on purpose with one ``except``.

Each subclass also derives from the builtin it refines (``ValueError`` for bad input,
``RuntimeError`` for a failure while running), so existing ``except ValueError`` code keeps
working.
"""

from __future__ import annotations


class PumaIsmcError(Exception):
    """Root of every error raised on purpose by puma_ismc."""


class ConfigError(PumaIsmcError, ValueError):
    """A configuration value is invalid; the message names the key and what is allowed."""


class PluginError(ConfigError):
    """A controller plug-in cannot be used: its import path does not resolve, it lacks
    ``reset`` or ``__call__``, or it was given parameters it does not take."""


class ModelError(PumaIsmcError, RuntimeError):
    """The MJCF plant cannot be found, read or compiled."""


class IKError(PumaIsmcError, RuntimeError):
    """Inverse kinematics of eq. 25 did not converge (the point is out of reach)."""


class LogError(PumaIsmcError, RuntimeError):
    """An MCAP log cannot be read: missing, not MCAP, or not written by this harness."""


class ReplayError(PumaIsmcError, RuntimeError):
    """The Meshcat replay cannot be built or served."""


class SchedulerError(PumaIsmcError, RuntimeError):
    """The Dask scheduler of a sweep cannot be reached or has no workers; names the address."""
