"""How far the drawings agree with each other: what each view drew that the others carve away.

The exact visual hull projects into every view inside that view's silhouette. Where views agree
(one character, one pose, right angles and axes) it fills the silhouette; a pose that differs, an
angle or an axis that is off makes the other views carve away part of what the view drew. Those
pixels, less a thin band along the outline that pixel rounding and line jitter leave, are the
view's unexplained pixels (paper §2 assumes they are none; its Fig. 2 shows why they are not).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from toonstudio.core.frame import ViewFrame
from toonstudio.reconstruction.hull import compute_hull, hull_mask

__all__ = ["ViewConsistency", "view_consistency", "consistency_report", "unexplained_total"]

#: unexplained areas thinner than this (px) are the outline's rounding and jitter, not a disagreement
BAND_PX = 2
#: a view whose unexplained pixels are over this share of its silhouette is warned about
WARN_FRACTION = 0.01
#: regions smaller than this share of the silhouette are not listed
REGION_FRACTION = 0.002


@dataclass(frozen=True)
class ViewConsistency:
    """One view: its unexplained pixels (H, W) bool, their share of its silhouette, and how much
    of the other views' drawings it alone carves away (`carves_others`, a share of their pixels;
    None when no view is over WARN_FRACTION and it was not worked out)."""

    view: int
    unexplained: np.ndarray
    fraction: float
    carves_others: float | None = None


def _unexplained(silhouette: np.ndarray, carved: np.ndarray) -> np.ndarray:
    """Drawn pixels (H, W) bool that the hull leaves out, less bands under BAND_PX wide (an opening)."""
    gone = (silhouette & ~carved).astype(np.uint8)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * BAND_PX + 1, 2 * BAND_PX + 1))
    return cv2.morphologyEx(gone, cv2.MORPH_OPEN, kernel) > 0


def _carved(silhouettes, frames, carving: list[int], judged: list[int], extra) -> list[np.ndarray]:
    """The hull of the views `carving` (plus `extra`) seen in each of the views `judged`: (H, W) bool."""
    hull = compute_hull([silhouettes[i] for i in carving] + list(extra[0]), [frames[i] for i in carving] + list(extra[1]))
    return [hull_mask(hull, frames[i], frames[i].angle_deg, *silhouettes[i].shape[::-1]) > 0 for i in judged]


def view_consistency(silhouettes: list[np.ndarray], frames: list[ViewFrame],
                     extra: tuple[list, list] = ([], [])) -> list[ViewConsistency]:
    """For each view (silhouettes (H_i, W_i) bool, frames), the drawn pixels the other views carve
    away. `extra` (silhouettes, frames): more views that carve but are not judged (mirrored ones).

    When some view is over WARN_FRACTION, each view's `carves_others` is also found, by leaving it
    out: a view drawn in another pose carves the others, and they carve it, but only leaving it out
    gives the others back. Raises HullError when the views do not intersect.
    """
    every = list(range(len(silhouettes)))
    out = []
    for i, carved in zip(every, _carved(silhouettes, frames, every, every, extra)):
        gone = _unexplained(silhouettes[i], carved)
        out.append(ViewConsistency(i, gone, float(gone.sum() / max(int(silhouettes[i].sum()), 1))))
    if len(every) < 3 or max(c.fraction for c in out) <= WARN_FRACTION:
        return out
    drawn = [int(s.sum()) for s in silhouettes]
    for i in every:
        others = [j for j in every if j != i]
        back = sum(int(out[j].unexplained.sum()) - int(_unexplained(silhouettes[j], without).sum())
                   for j, without in zip(others, _carved(silhouettes, frames, others, others, extra)))
        out[i] = replace(out[i], carves_others=max(back, 0) / max(sum(drawn[j] for j in others), 1))
    return out
def unexplained_total(silhouettes: list[np.ndarray], frames: list[ViewFrame]) -> float:
    """The views' drawn pixels (all of them, bands too) that the hull leaves out, over all their
    silhouettes' pixels: what calibration makes least."""
    every = list(range(len(silhouettes)))
    gone = sum(int((s & ~c).sum()) for s, c in zip(silhouettes, _carved(silhouettes, frames, every, every, ([], []))))
    return gone / max(sum(int(s.sum()) for s in silhouettes), 1)


def _regions(c: ViewConsistency, frame: ViewFrame, drawn: int) -> list[dict]:
    """The unexplained pixels' pieces, largest first: height band (world units, from the frame)
    and side of the axis in the image, and their share of the silhouette."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(c.unexplained.astype(np.uint8), connectivity=8)
    out = []
    for k in np.argsort(-stats[1:, cv2.CC_STAT_AREA]) + 1:
        area = int(stats[k, cv2.CC_STAT_AREA])
        if area < REGION_FRACTION * drawn:
            break
        top, h = stats[k, cv2.CC_STAT_TOP], stats[k, cv2.CC_STAT_HEIGHT]
        left, w = stats[k, cv2.CC_STAT_LEFT], stats[k, cv2.CC_STAT_WIDTH]
        middle = left + w / 2
        side = "left" if middle < frame.axis_x - 0.1 * w else "right" if middle > frame.axis_x + 0.1 * w else "middle"
        out.append({"heights": [round(float(frame.height_of_row(top + h)), 4), round(float(frame.height_of_row(top)), 4)],
                    "rows": [int(top), int(top + h)], "side": side,
                    "fraction": round(area / max(drawn, 1), 5)})
    return out


def consistency_report(views: list[ViewConsistency], silhouettes: list[np.ndarray], frames: list[ViewFrame],
                       images: list[str]) -> dict:
    """report.json's `consistency`: `ranking` (the view that disagrees most first: the one whose
    leaving out would explain the most drawn pixels, its own and those it carves from the others;
    each with view, image, unexplained_fraction, carves_others, regions) and `warnings` (one line a
    view over WARN_FRACTION)."""
    drawn = [int(s.sum()) for s in silhouettes]

    def blame(c: ViewConsistency) -> float:
        """The drawn pixels left out that leaving this view out would explain: its own, and the
        others' it alone carves away."""
        return c.fraction * drawn[c.view] + (c.carves_others or 0.0) * (sum(drawn) - drawn[c.view])

    ranking = [{"view": c.view, "image": images[c.view], "unexplained_fraction": round(c.fraction, 5),
                "carves_others": None if c.carves_others is None else round(c.carves_others, 5),
                "regions": _regions(c, frames[c.view], drawn[c.view])}
               for c in sorted(views, key=blame, reverse=True)]
    warnings = []
    for r in sorted(ranking, key=lambda r: r["view"]):
        if r["unexplained_fraction"] > WARN_FRACTION:
            where = ", ".join(f"{g['side']} side, heights {g['heights'][0]:g} to {g['heights'][1]:g}" for g in r["regions"][:3])
            culprit = ranking[0]["view"]
            warnings.append(f"views[{r['view']}] ({r['image']}): the other views carve away "
                            f"{100 * r['unexplained_fraction']:.1f} % of this drawing ({where}; consistency_{r['view']}.png "
                            "shows it in red): " + ("this view disagrees most with the others" if culprit == r["view"]
                                                    else f"views[{culprit}] disagrees most with the others")
                            + "; check its pose, angle_deg and axis_x")
    return {"ranking": ranking, "warnings": warnings}
