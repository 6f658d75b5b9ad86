"""gesture-pick: the object the hand points at.

`snap.decision = "posterior"` (the default): the posterior over objects from the still run's
mean and covariance, decided per point (services/snap/posterior.py); two objects above the
ambiguity floor are ambiguous. `"window"`: the reference's rule, the object nearest the stable
mean of the last N pointed points; two nearly equally near objects are ambiguous.

With a group in the goal it only considers that group (the speech -> gesture flow, also known
as gesture-object). When ambiguous it keeps waiting, unless the goal allows an ambiguous answer
(the fusion criterion resolves it with speech).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from schemas.action import Candidate, SelectionResult
from schemas.base import WORKPLANE_FRAME, Point3
from services.snap.base import Decision, Evidence, Selected, Strategy, TargetObject, Waiting
from services.snap.nearest import ambiguous, confidence, rank
from services.snap.pointing import best_pointing
from services.snap.posterior import F, StillRun, Weighed, pick_posterior
from services.snap.sequential import decide_posterior
from services.snap.vocabulary import Vocabulary, group_members

#: Candidates reported with a result, nearest first.
TOP_K = 3


class GesturePick(Strategy):
    name: ClassVar[str] = "gesture-pick"
    needs: ClassVar[frozenset[str]] = frozenset({"points", "objects"})

    def decide(self, evidence: Evidence) -> Decision:
        if self.settings.decision == "window":
            return self._window(evidence)
        return self._posterior(evidence)

    def _objects(self, evidence: Evidence) -> list[TargetObject] | Waiting:
        objects = list(evidence.objects)
        group = self.goal.group
        if group is not None:
            objects = group_members(objects, group, Vocabulary(self.settings.vocabulary, "object"))
        if not objects:
            where = f" of group {group}" if group else ""
            return Waiting(f"no objects{where} in view: {evidence.objects_note}".rstrip(": "))
        return objects

    def _posterior(self, evidence: Evidence) -> Decision:
        s = self.settings
        found = self._objects(evidence)
        # No objects is a gate on a still run, so the hand's state is said first (as the
        # window rule's order does).
        objects = [] if isinstance(found, Waiting) else found
        centres = np.array([(o.x, o.y) for o in objects], dtype=np.float64)

        def score(run: StillRun) -> Weighed | str:
            if isinstance(found, Waiting):
                return found.text
            mx, my = run.mean
            nearest = min(objects, key=lambda o: (o.distance_xy(mx, my), o.id))
            d = nearest.distance_xy(mx, my)
            if d > s.max_object_distance_m:
                return f"not pointing at an object: nearest {nearest.name} {d * 100:.1f} cm away"
            p = pick_posterior(run.mean, run.cov, centres, s.posterior.object_sigma_m)
            return Weighed(p, p)

        out = decide_posterior(
            evidence, s, score, lambda i: objects[i].id, self.goal.allow_ambiguous
        )
        if isinstance(out, Waiting):
            return out
        run, j = out.run, out.judgement
        mx, my = run.mean
        first = objects[j.order[0]]
        return Selected(
            SelectionResult(
                strategy=self.name,
                kind="object",
                target_id=first.id,
                target_name=first.name,
                position=first.point(),
                gesture_point=Point3(frame=WORKPLANE_FRAME, x=mx, y=my, z=0.0),
                spread_m=run.spread_m,
                distance_m=first.distance_xy(mx, my),
                ambiguous=j.ambiguous,
                confidence=min(1.0, j.best),
                hand=out.hand,
                candidates=_candidates(objects, j.order, j.probs, mx, my),
                evidence_stamp=run.newest_stamp,
                decision=out.kind,
                samples=run.n,
                stamp=evidence.now,
            )
        )

    def _window(self, evidence: Evidence) -> Decision:
        s = self.settings
        p = best_pointing(evidence, s.window, s.radius_m, s.max_age_s, s.max_gap_s)
        st = p.stability
        if not st.stable or st.mean is None:
            return Waiting(p.text, st.count, st.spread_m)
        objects = self._objects(evidence)
        if isinstance(objects, Waiting):
            return objects
        mx, my = st.mean
        ranked = rank(objects, mx, my)
        first = ranked[0]
        if first.distance_m > s.max_object_distance_m:
            return Waiting(
                f"not pointing at an object: nearest {first.obj.name} "
                f"{first.distance_m * 100:.1f} cm away",
                st.count,
                st.spread_m,
            )
        is_ambiguous = ambiguous(ranked, s.ambiguity_margin_m)
        if is_ambiguous and not self.goal.allow_ambiguous:
            second = ranked[1]
            return Waiting(
                f"ambiguous: {first.obj.id} {first.distance_m * 100:.1f} cm or "
                f"{second.obj.id} {second.distance_m * 100:.1f} cm away",
                st.count,
                st.spread_m,
            )
        return Selected(
            SelectionResult(
                strategy=self.name,
                kind="object",
                target_id=first.obj.id,
                target_name=first.obj.name,
                position=first.obj.point(),
                gesture_point=Point3(frame=WORKPLANE_FRAME, x=mx, y=my, z=0.0),
                spread_m=st.spread_m,
                distance_m=first.distance_m,
                ambiguous=is_ambiguous,
                confidence=confidence(ranked),
                hand=p.hand,
                candidates=[r.obj.candidate(r.distance_m) for r in ranked[:TOP_K]],
                evidence_stamp=p.newest,
                decision="window",
                samples=st.count,
                stamp=evidence.now,
            )
        )


def _candidates(
    objects: Sequence[TargetObject], order: Sequence[int], probs: F, x: float, y: float
) -> list[Candidate]:
    """The TOP_K most probable, with their posterior and distance from the mean."""
    out = []
    for i in order[:TOP_K]:
        c = objects[i].candidate(objects[i].distance_xy(x, y))
        out.append(c.model_copy(update={"probability": min(1.0, max(0.0, float(probs[i])))}))
    return out
