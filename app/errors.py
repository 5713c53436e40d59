"""Typed errors of the application layer (plans, config, calibration, storage, runs).

Every message says what is wrong and what the operator should do about it; the CLI prints
the message on one line and exits with code 2.
"""

from __future__ import annotations


class EffmassError(Exception):
    """Base of every error the application raises for an operator to act on."""


class PlanError(EffmassError, ValueError):
    """A frequency plan or sweep settings are invalid or exceed an instrument's limits."""


class UsageError(EffmassError, ValueError):
    """Command-line options that conflict, or that the chosen mode would ignore."""


class ConfigError(EffmassError, ValueError):
    """A rig configuration file is missing, unreadable or has a wrong or missing key."""


class CalibrationError(EffmassError):
    """A calibration is missing, inconsistent or cannot be computed from its data."""


class StorageError(EffmassError):
    """A run file cannot be written or read as the layout requires."""


class MeasurementError(EffmassError, ValueError):
    """A record cannot be turned into a measurement (too short, NaN samples, bad timing)."""


class SubscriberFailed(EffmassError):
    """A listener of a run (storage, live view) raised; the run stops so no data is lost."""


class AbortedError(EffmassError):
    """An operation was stopped on request before it completed."""


class SweepAborted(AbortedError):
    """A sweep stopped before its last point; ``reason`` says why."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class LevelAlarm(SweepAborted):
    """The control channel left the abort window around its target level."""


class RunStateError(EffmassError, RuntimeError):
    """A request the run's present state does not allow (resume while running, pause after
    a stop); ``state`` and ``request`` name both, the message what the state allows."""

    def __init__(self, state: str, request: str, message: str):
        super().__init__(message)
        self.state = state
        self.request = request
