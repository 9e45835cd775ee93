"""Resume bookkeeping: which frames of a budget's dataset are complete, and their split lists."""

from __future__ import annotations

from pathlib import Path

from polarwater_detector import fileio, layout
from polarwater_experiments.render_budget.plan import SEQ


def frame_done(data: Path, seq: str, frame: int) -> bool:
    """Whether a frame of a budget dataset is complete: its metadata and every file it names exist.

    (The budget datasets keep no manifest; the metadata is written last.)
    """
    meta = data / layout.meta_path(seq, frame)
    if not meta.is_file():
        return False
    files = fileio.read_json(meta, "frame metadata").get("files", {})
    return all((data / f).is_file() for f in files.values())


def _frame_of(line: str) -> int:
    """Frame number of a split-list line (its image is ``.../img_%09d.<format>``)."""
    return int(Path(line.split()[0]).stem.rsplit("_", 1)[1])


def complete_split_lists(data: Path) -> dict[str, int]:
    """Rewrite ``budget_{train,test}.txt`` to the frames written so far; returns their counts.

    A partial run scores the detector on the frames it has; a finished run's
    lists are complete again.
    """
    counts = {}
    for split in ("train", "test"):
        path = data / layout.list_name(SEQ, split)
        lines = [line for line in path.read_text().splitlines() if frame_done(data, SEQ, _frame_of(line))]
        fileio.write_text(path, layout.list_text(lines))
        counts[split] = len(lines)
    return counts
