"""Leak checks for detection splits: no world, puddle instance or frame on both sides.

A held-out protocol is only as good as its split. :func:`split_leaks` takes the frames a
detector trains on and the frames it is scored on and lists what they share: sequences
(worlds), puddle instances (a world's instance ids, read from ``gt/<seq>/instance_*.png``)
and frames. :func:`check_no_leak` raises when a split meant to be held out shares any.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from polarwater_detector.dataset import FrameRecord


@dataclass(frozen=True)
class Leaks:
    """What a training set and a test set share."""

    worlds: list[str]
    puddles: list[tuple[str, int]]
    frames: list[str]

    @property
    def empty(self) -> bool:
        """True when the sets share nothing."""
        return not (self.worlds or self.puddles or self.frames)

    def describe(self) -> dict[str, Any]:
        """Counts and the first few of each, for a result's JSON."""
        return {
            "worlds": len(self.worlds),
            "puddles": len(self.puddles),
            "frames": len(self.frames),
            "examples": {
                "worlds": self.worlds[:3],
                "puddles": [list(p) for p in self.puddles[:3]],
                "frames": self.frames[:3],
            },
        }


def puddle_instances(records: Iterable[FrameRecord]) -> set[tuple[str, int]]:
    """The ``(sequence, instance id)`` of every puddle visible in the records' instance maps.

    Frames without an instance map (real data) contribute none.
    """
    seen: set[tuple[str, int]] = set()
    for record in records:
        path = record.gt_path("instance")
        if path is None:
            continue
        ids = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if ids is None:
            raise ValueError(f"unreadable instance map {path}")
        seen |= {(record.seq, int(i)) for i in np.unique(ids) if i}
    return seen


def split_leaks(train: list[FrameRecord], test: list[FrameRecord]) -> Leaks:
    """What the training records and the test records share: worlds, puddle instances, frames."""
    frames = sorted({str(r.image.resolve()) for r in train} & {str(r.image.resolve()) for r in test})
    worlds = sorted({r.seq for r in train} & {r.seq for r in test})
    puddles = sorted(puddle_instances(train) & puddle_instances(test))
    return Leaks(worlds, puddles, frames)


class SplitLeakError(AssertionError):
    """A split meant to be held out shares worlds, puddles or frames."""


def check_no_leak(
    train: list[FrameRecord], test: list[FrameRecord], what: str, same_world: bool = False
) -> Leaks:
    """Raise :class:`SplitLeakError` naming ``what`` when :func:`split_leaks` finds anything shared.

    With ``same_world`` (a held-out stretch of one world) the world may be shared, its puddles and
    frames not.
    """
    leaks = split_leaks(train, test)
    if same_world:
        leaks = Leaks([], leaks.puddles, leaks.frames)
    if not leaks.empty:
        raise SplitLeakError(f"{what}: train and test share {leaks.describe()}")
    return leaks
