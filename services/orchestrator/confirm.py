"""Confirmed selections for the pointer's online correction: a grasp, or the operator's "yes".

A gesture selection of one object that became a pick (or give) command pairs the pointed
window's mean with the object's position. The cell has no robot result key yet, so the command
the orchestrator publishes stands for the grasp: a cell whose robot reports a failed grasp
should leave "grasp" out of `pointer.online_correction.sources` and confirm by speech. With
"speech" (and no "grasp"), the pair waits `orchestrator.confirm_window_s` for a transcript that
is one of `orchestrator.confirm_words`. Each selection confirms once.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from schemas.action import SelectionResult
from schemas.base import WORKPLANE_FRAME, Point3
from schemas.pointer import PointingConfirmation
from services.speech.words import tokens

log = logging.getLogger(__name__)

#: Tasks whose command grasps the selected object.
GRASPING = ("pick", "give")


@dataclass
class _Pending:
    confirmation: PointingConfirmation
    at: float


class Confirmer:
    """Publishes PointingConfirmations; does nothing when the online correction is off."""

    def __init__(
        self,
        camera_id: str,
        sources: Sequence[str],
        words: Sequence[str],
        window_s: float,
        publish: Callable[[PointingConfirmation], None],
    ) -> None:
        self.camera_id = camera_id
        self.sources = set(sources)
        self.words = [tokens(w) for w in words if tokens(w)]
        self.window_s = window_s
        self.publish = publish
        self.pending: _Pending | None = None

    def selected(self, task_id: str, task: str, r: SelectionResult, now: float) -> None:
        """A selection became a command: confirm it now (grasp) or hold it for a yes."""
        c = self._confirmation(task_id, task, r, now)
        if c is None:
            return
        if "grasp" in self.sources:
            self.pending = None
            self._send(c)
        elif "speech" in self.sources:
            self.pending = _Pending(c, now)

    def heard(self, text: str, now: float) -> bool:
        """A final transcript: True when it was the yes a held selection waited for."""
        p = self.pending
        if p is None:
            return False
        if now - p.at > self.window_s:
            self.pending = None
            return False
        said = tokens(text)
        if not any(said[: len(w)] == w for w in self.words):
            return False
        self.pending = None
        self._send(p.confirmation.model_copy(update={"source": "speech", "stamp": now}))
        return True

    def _confirmation(
        self, task_id: str, task: str, r: SelectionResult, now: float
    ) -> PointingConfirmation | None:
        if task not in GRASPING or r.kind != "object" or r.ambiguous:
            return None
        if r.gesture_point is None or r.hand is None or r.position is None:
            return None  # not a gesture selection: nothing the pointer can learn from
        g, t = r.gesture_point, r.position
        return PointingConfirmation(
            camera_id=self.camera_id,
            hand=r.hand,
            gesture_point=Point3(frame=WORKPLANE_FRAME, x=g.x, y=g.y, z=0.0),
            target=Point3(frame=WORKPLANE_FRAME, x=t.x, y=t.y, z=t.z),
            source="grasp",
            task_id=task_id,
            stamp=now,
        )

    def _send(self, c: PointingConfirmation) -> None:
        log.info(
            "confirm %s hand (%s): pointed (%.3f, %.3f), object (%.3f, %.3f) m",
            c.hand,
            c.source,
            c.gesture_point.x,
            c.gesture_point.y,
            c.target.x,
            c.target.y,
        )
        self.publish(c)
