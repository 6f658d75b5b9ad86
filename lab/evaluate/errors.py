"""The two ways an evaluation stops: arguments it cannot run with, and a run that failed."""

from __future__ import annotations


class ProtocolError(ValueError):
    """Arguments the protocol cannot run with; the message says what to fix."""


class EvaluationError(RuntimeError):
    """A run that could not produce results (services crashed, never ready, no truth)."""
