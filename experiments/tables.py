"""Result tables with a caption and units, written as HTML and as Markdown from one description.

A :class:`Table` holds raw values; each :class:`Column` says how to show them (a format, a
unit, an optional group heading). Numeric columns are right-aligned in both outputs, and a
missing value (``None``) is written ``n/a``. A :class:`Measured` value, a mean with its standard
error, is one ``value +- se`` cell rounded to its error (:func:`round_to_uncertainty`), which
:func:`overstated` can check.

>>> table = Table(
...     "Two sequences.",
...     (Column("sequence"), Column("recall", unit="fraction", fmt="{:.3f}")),
...     [("on_road", 0.96), ("off_road", None)],
... )
>>> print(table.to_markdown())
Table: Two sequences.
<BLANKLINE>
| sequence | recall [fraction] |
| :--- | ---: |
| on_road | 0.960 |
| off_road | n/a |
"""

from __future__ import annotations

import html
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

MISSING = "n/a"


class Measured(NamedTuple):
    """A value with its standard error, for a table cell; ``se`` None or 0: the value alone."""

    value: float | None
    se: float | None


@dataclass(frozen=True)
class Column:
    """How one column is headed and its values written.

    Attributes
    ----------
    name : str
        Heading (under ``group`` when that is set).
    unit : str
        Unit shown in brackets after the heading; empty for names and counts without one.
    fmt : str or None
        ``str.format`` pattern for the values; None writes them as text, left-aligned.
    group : str
        Heading shared by neighbouring columns (an HTML header cell spanning them).
    """

    name: str
    unit: str = ""
    fmt: str | None = None
    group: str = ""

    @property
    def numeric(self) -> bool:
        """Whether the column holds numbers (formatted and right-aligned)."""
        return self.fmt is not None

    @property
    def heading(self) -> str:
        """``name [unit]``, or the name alone."""
        return f"{self.name} [{self.unit}]" if self.unit else self.name

    @property
    def full_heading(self) -> str:
        """``group name [unit]``: the heading where no group cell stands above it."""
        name = f"{self.group} {self.name}" if self.group else self.name
        return f"{name} [{self.unit}]" if self.unit else name

    def cell(self, value: Any) -> str:
        """One value as text: formatted when numeric, ``n/a`` when missing.

        A :class:`Measured` value is written ``value +- se`` rounded to the error, or with the
        column's format where it has no error.

        >>> column = Column("precision", fmt="{:.3f}")
        >>> column.cell(Measured(0.77065, 0.00271)), column.cell(Measured(0.77065, None))
        ('0.771 +- 0.003', '0.771')
        >>> column.cell(Measured(None, 0.1)), column.cell(0.5)
        ('n/a', '0.500')
        """
        if isinstance(value, Measured):
            if value.value is not None and value.se is not None and value.se > 0.0:
                return round_to_uncertainty(value.value, value.se)
            value = value.value
        if value is None:
            return MISSING
        return self.fmt.format(value) if self.fmt is not None else str(value)


@dataclass(frozen=True)
class Table:
    """A captioned table of raw values; see :class:`Column` for how each column is shown."""

    caption: str
    columns: tuple[Column, ...]
    rows: Sequence[Sequence[Any]]
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        for row in self.rows:
            if len(row) != len(self.columns):
                raise ValueError(
                    f"table {self.caption!r}: a row has {len(row)} cells for {len(self.columns)} columns"
                )

    def _groups(self) -> list[tuple[str, int]]:
        spans: list[tuple[str, int]] = []
        for column in self.columns:
            if spans and column.group and spans[-1][0] == column.group:
                spans[-1] = (column.group, spans[-1][1] + 1)
            else:
                spans.append((column.group, 1))
        return spans

    def to_html(self) -> str:
        """A ``<table>`` with ``<caption>``, a header (two rows when columns are grouped), and notes below."""
        esc = html.escape
        head = []
        grouped = any(c.group for c in self.columns)
        if grouped:
            cells = "".join(
                f'<th colspan="{span}" scope="colgroup">{esc(name)}</th>' if name else "<th></th>"
                for name, span in self._groups()
            )
            head.append(f"<tr>{cells}</tr>")
        head.append(
            "<tr>"
            + "".join(
                f'<th scope="col"{" class=num" if c.numeric else ""}>{esc(c.heading)}</th>'
                for c in self.columns
            )
            + "</tr>"
        )
        body = [
            "<tr>"
            + "".join(
                f"<td{' class=num' if c.numeric else ''}>{esc(c.cell(v))}</td>"
                for c, v in zip(self.columns, row, strict=True)
            )
            + "</tr>"
            for row in self.rows
        ]
        notes = "".join(f"<p class=note>{esc(n)}</p>" for n in self.notes)
        return (
            f"<div class=table-wrap><table><caption>{esc(self.caption)}</caption>"
            f"<thead>{''.join(head)}</thead><tbody>{''.join(body)}</tbody></table>{notes}</div>"
        )

    def to_markdown(self) -> str:
        """A pipe table under a ``Table: caption`` line; group headings joined to the column names."""

        def text(value: str) -> str:
            return value.replace("|", "\\|")

        headings = [text(c.full_heading) for c in self.columns]
        lines = [
            f"Table: {text(self.caption)}",
            "",
            "| " + " | ".join(headings) + " |",
            "| " + " | ".join("---:" if c.numeric else ":---" for c in self.columns) + " |",
        ]
        lines += [
            "| " + " | ".join(text(c.cell(v)) for c, v in zip(self.columns, row, strict=True)) + " |"
            for row in self.rows
        ]
        if self.notes:
            lines += ["", *self.notes]
        return "\n".join(lines)


def quantity(key: str) -> tuple[str, str]:
    """A result key's label and unit: ``height_m_error`` is ('height error', 'm').

    The unit is the key's ``m``, ``deg``, ``px`` or ``s`` word; the rest, joined by spaces, is
    the label.

    >>> quantity("horizon_row_error_px"), quantity("theta_p95_abs_deg"), quantity("flagged")
    (('horizon row error', 'px'), ('theta p95 abs', 'deg'), ('flagged', ''))
    """
    words = key.split("_")
    units = [w for w in words if w in {"m", "deg", "px", "s"}]
    label = " ".join(w for w in words if w not in units)
    return label, units[-1] if units else ""


def round_to_uncertainty(value: float, uncertainty: float | None, sign: bool = False) -> str:
    """``value +- uncertainty`` with the uncertainty to one significant digit (two if it starts with 1).

    Without a positive uncertainty the value is written to three significant digits. ``sign``
    writes a ``+`` before a positive value (for differences).

    >>> round_to_uncertainty(1.8763, 0.0432), round_to_uncertainty(12.345, 1.42)
    ('1.88 +- 0.04', '12.3 +- 1.4')
    >>> round_to_uncertainty(0.0302, 0.0049, sign=True), round_to_uncertainty(-0.0003, 0.0)
    ('+0.030 +- 0.005', '-0.0003')
    >>> round_to_uncertainty(312.0, 22.6), round_to_uncertainty(0.01, 0.199)
    ('310 +- 20', '0.01 +- 0.20')
    """
    plus = "+" if sign else ""
    if uncertainty is None or not math.isfinite(uncertainty) or uncertainty <= 0.0:
        return f"{value:{plus}.3g}"
    exponent = math.floor(math.log10(uncertainty))
    digits = 2 if f"{uncertainty:e}".startswith("1") else 1
    decimals = digits - 1 - exponent
    if decimals < 0:  # an uncertainty of tens or more: round both to its leading digit's place
        value, uncertainty = round(value, decimals), round(uncertainty, decimals)
        decimals = 0
    return f"{value:{plus}.{decimals}f} +- {uncertainty:.{decimals}f}"


PLUS_MINUS = re.compile(r"([-+]?\d+(?:\.(\d+))?) (?:\+-|±) (\d+(?:\.(\d+))?)")
"""``value +- error`` (or ``±``) in printed text."""


def overstated(text: str) -> list[str]:
    """The ``value +- error`` pairs of ``text`` that show more digits than the error supports.

    An error is written to one significant digit, two when it starts with 1 (and 20, a rounded 0.196
    for example), and its value to the same decimal place (the rule of :func:`round_to_uncertainty`).

    >>> overstated("0.144 +- 0.006, 0.1438 +- 0.0061, 0.81 +- 0.03, 12.3 +- 1.4, 0.01 +- 0.20, 312 +- 23")
    ['0.1438 +- 0.0061', '312 +- 23']
    """
    found = []
    for match in PLUS_MINUS.finditer(text):
        digits = match.group(3).replace(".", "").lstrip("0")
        supported = len(digits) <= 1 or (len(digits) == 2 and (digits[0] == "1" or digits == "20"))
        if not supported or len(match.group(2) or "") != len(match.group(4) or ""):
            found.append(match.group(0))
    return found


def study_markdown(heading: str, findings: Sequence[str], tables: Sequence[Table]) -> str:
    """A study's Markdown page: the heading, its findings as a list, then each table.

    >>> print(study_markdown("A study", ["it works"], []), end="")
    # A study
    <BLANKLINE>
    - it works
    """
    lines = [f"# {heading}", "", *(f"- {line}" for line in findings)]
    for table in tables:
        lines += ["", table.to_markdown()]
    return "\n".join(lines) + "\n"
