"""gesture-place: the area the hand points at.

`snap.decision = "posterior"` (the default): the mass of the still run's mean distribution inside
each area polygon, normalised over the areas, decided per point (services/snap/posterior.py).
`"window"`: the reference's rule, the area containing the stable mean of the last N points, else
the area whose centre is nearest. Either way `max_area_distance_m` bounds how far outside the
areas the mean may be.
"""

from __future__ import annotations

from typing import Any, ClassVar

from schemas.action import Candidate, SelectionResult
from schemas.base import WORKPLANE_FRAME, Point3
from services.snap.areas import Area, areas_of
from services.snap.base import Decision, Evidence, Failed, Selected, Strategy, Waiting
from services.snap.pointing import best_pointing
from services.snap.posterior import StillRun, Weighed, place_posterior
from services.snap.sequential import decide_posterior

#: Candidates reported with a result, most probable first.
TOP_K = 3


def _where(areas: list[Area], mx: float, my: float) -> tuple[Area, float]:
    """The area containing the point (nearest centre among those), else the nearest centre;
    and the distance to it (0 inside)."""
    inside = [a for a in areas if a.contains(mx, my)]
    if inside:
        return min(inside, key=lambda a: a.distance_to_center(mx, my)), 0.0
    area = min(areas, key=lambda a: a.distance_to_center(mx, my))
    return area, area.distance_to_center(mx, my)


def _point(x: float, y: float) -> Point3:
    return Point3(frame=WORKPLANE_FRAME, x=x, y=y, z=0.0)


class GesturePlace(Strategy):
    name: ClassVar[str] = "gesture-place"
    needs: ClassVar[frozenset[str]] = frozenset({"points"})

    def decide(self, evidence: Evidence) -> Decision:
        areas = areas_of(self.settings.areas)
        if not areas:
            return Failed("no areas configured (snap.areas)")
        if self.settings.decision == "window":
            return self._window(evidence, areas)
        return self._posterior(evidence, areas)

    def _too_far(self, area: Area, distance: float) -> str | None:
        limit = self.settings.max_area_distance_m
        if limit is not None and distance > limit:
            return f"not pointing at an area: nearest {area.name} {distance * 100:.1f} cm away"
        return None

    def _posterior(self, evidence: Evidence, areas: list[Area]) -> Decision:
        polygons = [a.corners for a in areas]
        centres = [a.center for a in areas]

        def score(run: StillRun) -> Weighed | str:
            area, distance = _where(areas, *run.mean)
            far = self._too_far(area, distance)
            if far is not None:
                return far
            return place_posterior(run.mean, run.cov, polygons, centres)

        out = decide_posterior(
            evidence, self.settings, score, lambda i: areas[i].id, self.goal.allow_ambiguous
        )
        if isinstance(out, Waiting):
            return out
        run, j = out.run, out.judgement
        mx, my = run.mean
        area = areas[j.order[0]]
        distance = 0.0 if area.contains(mx, my) else area.distance_to_center(mx, my)
        candidates = [
            Candidate(
                id=areas[i].id,
                name=areas[i].name,
                position=_point(*areas[i].center),
                distance_m=0.0
                if areas[i].contains(mx, my)
                else areas[i].distance_to_center(mx, my),
                probability=min(1.0, max(0.0, float(j.probs[i]))),
            )
            for i in j.order[:TOP_K]
        ]
        return self._selected(
            area,
            (mx, my),
            distance,
            evidence.now,
            spread_m=run.spread_m,
            hand=out.hand,
            evidence_stamp=run.newest_stamp,
            decision=out.kind,
            samples=run.n,
            ambiguous=j.ambiguous,
            confidence=min(1.0, j.best),
            candidates=candidates,
        )

    def _window(self, evidence: Evidence, areas: list[Area]) -> Decision:
        s = self.settings
        p = best_pointing(evidence, s.window, s.radius_m, s.max_age_s, s.max_gap_s)
        st = p.stability
        if not st.stable or st.mean is None:
            return Waiting(p.text, st.count, st.spread_m)
        mx, my = st.mean
        area, distance = _where(areas, mx, my)
        far = self._too_far(area, distance)
        if far is not None:
            return Waiting(far, st.count, st.spread_m)
        return self._selected(
            area,
            (mx, my),
            distance,
            evidence.now,
            spread_m=st.spread_m,
            hand=p.hand,
            evidence_stamp=p.newest,
            decision="window",
            samples=st.count,
        )

    def _selected(
        self,
        area: Area,
        gesture_xy: tuple[float, float],
        distance: float,
        now: float,
        **decided: Any,
    ) -> Selected:
        """The area selected, where the gesture was, and how each rule came to it."""
        return Selected(
            SelectionResult(
                strategy=self.name,
                kind="area",
                target_id=area.id,
                target_name=area.name,
                position=_point(*area.center),
                gesture_point=_point(*gesture_xy),
                distance_m=distance,
                stamp=now,
                **decided,
            )
        )
