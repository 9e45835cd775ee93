"""The report's layout: real tables with captions and units, numbers right-aligned, captioned figures."""

import base64
import json
import re
from html.parser import HTMLParser

import cv2
import numpy as np
import pytest
from polarwater_experiments import figures
from polarwater_experiments.tables import Column, Table, overstated, round_to_uncertainty


class _Page(HTMLParser):
    """Tables (caption, header cells, body cells with their class), images and figure captions."""

    def __init__(self):
        super().__init__()
        self.tables, self.images, self.figcaptions, self.tags = [], [], [], []
        self._cell = None
        self._in = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.tags.append(tag)
        if tag == "table":
            self.tables.append({"caption": "", "head": [], "body": []})
        elif tag in ("caption", "figcaption"):
            self._in = tag
        elif tag in ("th", "td"):
            self._cell = [tag, attrs.get("class"), ""]
        elif tag == "img":
            self.images.append(attrs["src"])

    def handle_endtag(self, tag):
        if tag in ("th", "td") and self._cell:
            kind, cls, text = self._cell
            self.tables[-1]["head" if kind == "th" else "body"].append((cls, text.strip()))
            self._cell = None
        elif tag in ("caption", "figcaption"):
            self._in = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[2] += data
        elif self._in == "caption":
            self.tables[-1]["caption"] += data
        elif self._in == "figcaption":
            self.figcaptions.append(data)


NUMBER = re.compile(r"^-?\d+(\.\d+)?$")


def test_every_table_is_a_captioned_html_table_with_units_and_right_aligned_numbers(docs_report):
    results_folder, html_text, md = docs_report
    page = _Page()
    page.feed(html_text)
    assert "pre" not in page.tags
    captions = [t["caption"] for t in page.tables]
    # the validation claims, sweep, Table I + ground-truth check, 2 range, 2 budget, denoiser levels,
    # 2 detector bench, tracking, geometry, 2 realism (Table I and the range curve), 3 on-road
    # generalization (protocols, range, stress axes) and 4 off-road (the same and the film frame),
    # 3 rig comparison (Table I, Table I on the frames every capture keeps, the range bins), image
    # statistics, 6 surface classes (one a scenario), ablations, 3 run, and the 1280x720 on-road
    # section's stress axes and training-world curve, the error anatomy's 4 (summary, classes,
    # features, worlds), the family ablation's and the range worlds' 2 (the range, the stress axes)
    assert len(page.tables) == 47, captions
    for table in page.tables:
        assert table["caption"].strip(), table
        numbers = [(cls, text) for cls, text in table["body"] if NUMBER.match(text)]
        assert all(cls == "num" for cls, _ in numbers), (table["caption"], numbers[:5])
    headings = " ".join(text for t in page.tables for _, text in t["head"])
    for unit in ("[fraction]", "[frames]", "[m]", "[deg]", "[px]", "[s]"):
        assert unit in headings
    table1 = next(t for t in page.tables if t["caption"].startswith("Table I"))
    on_road = json.loads((results_folder / "table1" / "table1.json").read_text())["rows"]["on_road"]
    assert f"{on_road['with_azimuth']['precision']:.3f}" in [text for _, text in table1["body"]]
    assert len(page.figcaptions) == 23 and all("Look" in c for c in page.figcaptions)
    assert "north up and east on the left" in page.figcaptions[2]  # as sky_maps.sky_camera is oriented
    for src in page.images:
        data = np.frombuffer(base64.b64decode(src.split(",", 1)[1]), np.uint8)
        assert cv2.imdecode(data, cv2.IMREAD_COLOR) is not None

    assert "```" not in md
    assert md.count("Table: ") == 47
    assert "| sequence | source | train [frames] | test [frames] | accuracy without ψ [fraction] |" in md
    assert "| :--- | :--- | ---: | ---: | ---: |" in md
    assert md.count("![") == 23


SECTION = re.compile(r"<section(?: data-study=\"[a-z_0-9]+\")?><h2>(.*?)</h2>(.*?)</section>", re.S)
LONG_FLOAT = re.compile(r"\d\.\d{6,}")


def test_each_section_opens_with_its_verdict_and_every_number_is_rounded_to_its_error(docs_report):
    _, page, md = docs_report
    text = re.sub(r'src="data:[^"]*"', "", page)
    sections = SECTION.findall(text)
    without = {
        "Sky polarization (Fig. 2)",
        "Example frames",
        "Gallery of the rich and cloudy scenarios",
        "Run configuration, versions and timings",
    }
    for title, body in sections:
        if title in without:
            continue
        # the verdict first, then the figure (where there is one), then the details
        assert body.startswith("<p class=summary>"), title
        verdict = body[len("<p class=summary>") : body.index("</p>")]
        assert re.search(r"\d", verdict), (title, verdict)  # generated from the numbers
        if "<figure>" in body and "<table" in body:
            assert body.index("<figure>") < body.index("<table"), title
    assert len(sections) - len(without) == 20
    assert "holds at [" not in text and "fails at []" not in text  # the claims are a table now
    claims = next(body for title, body in sections if title.startswith("Energy model against"))
    assert '<th scope="col">fails at θ [deg]</th>' in claims
    for where, printed in (("report.html", text), ("report.md", md)):
        assert overstated(printed) == [], where
        assert LONG_FLOAT.findall(printed) == [], where


def test_the_rounding_check_catches_an_overstated_number():
    assert overstated("gain 0.1438 +- 0.0061") == ["0.1438 +- 0.0061"]
    assert overstated("gain 0.144 +- 0.006, kurtosis 310 +- 20") == []


def test_the_validation_figure_title_rounds_mu_to_its_error(monkeypatch, tmp_path):
    from pathlib import Path

    docs = Path(__file__).resolve().parents[1] / "docs" / "results"
    report = json.loads((docs / "validation.json").read_text())
    titles = []
    monkeypatch.setattr(
        figures, "write_figure", lambda path, fig, **kw: titles.append(fig._suptitle.get_text())
    )
    figures.plot_validation(report, tmp_path / "fig4.png")
    se = report["mu"]["unpolarized"]["mu_particles_se"]
    assert titles and LONG_FLOAT.findall(titles[0]) == [] and overstated(titles[0]) == []
    assert round_to_uncertainty(report["parameters"]["mu_particles"], se) in titles[0]


def test_table_rejects_ragged_rows_and_writes_missing_values():
    columns = (Column("name"), Column("value", unit="m", fmt="{:.1f}", group="g"))
    with pytest.raises(ValueError, match="1 cells for 2 columns"):
        Table("t", columns, [("a",)])
    html = Table("t", columns, [("a|b", None)]).to_html()
    assert '<th colspan="1" scope="colgroup">g</th>' in html and "<td class=num>n/a</td>" in html
    assert "| a\\|b | n/a |" in Table("t", columns, [("a|b", None)]).to_markdown()


def test_an_unclassified_example_frame_says_why(tmp_path, monkeypatch):
    written = []
    original = figures.plt.Axes.text

    def spy(self, x, y, s, *args, **kwargs):
        written.append(s)
        return original(self, x, y, s, *args, **kwargs)

    monkeypatch.setattr(figures.plt.Axes, "text", spy)
    rng = np.random.default_rng(0)
    row = {
        "left": rng.random((18, 32, 3)),
        "ratio": np.ones((18, 32)),
        "mask": np.zeros((18, 32)),
        "truth": np.zeros((18, 32)),
        "dolp": rng.random((18, 32)),
    }
    figures.plot_examples([row], tmp_path / "ok.png")
    assert written == []
    figures.plot_examples(
        [{**row, "flagged": "only 4% of disparities lie on the fitted plane"}], tmp_path / "x.png"
    )
    assert len(written) == 2 and all(
        "ground fit failed" in t and "4%" in t.replace("\n", " ") for t in written
    )


def test_the_budget_table_writes_each_detector_mean_with_its_error_in_one_cell():
    from pathlib import Path

    from polarwater_experiments.render_budget.presentation import budget_tables

    docs = Path(__file__).resolve().parents[1] / "docs" / "results"
    result = json.loads((docs / "budget.json").read_text())
    use = budget_tables(result)[1]
    text = use.to_markdown()
    headings = [c.full_heading for c in use.columns]
    assert "detector precision SE" not in headings and headings[-3:] == [
        "detector accuracy",
        "detector recall",
        "detector precision",
    ]
    scored = next(r for r in result["budgets"] if (r["detector"] or {}).get("se"))
    d = scored["detector"]
    cells = [round_to_uncertainty(d[m], d["se"][m]) for m in ("accuracy", "recall", "precision")]
    assert "| " + " | ".join(cells) + " |" in text, cells
    assert text.count(" +- ") >= 3 * 10 and overstated(text) == []


def test_detector_bench_tables_and_curve(tmp_path):
    from polarwater_experiments.bench_detector import bench_tables, largest_gap, largest_gap_error, plot_bench

    def entry(frame_s, scores=None):
        stages = {"disparity": frame_s / 2, "classify": frame_s / 2}
        return {"frame_s": frame_s, "frame_cpu_s": frame_s * 1.2, "stages_s": stages, "scores": scores}

    exact = {"accuracy": 0.99, "recall": 0.95, "precision": 0.80, "f1": 0.87}
    near = dict(exact, precision=0.803)
    far = dict(exact, recall=0.93)
    results = {
        "cpus": 2,
        "load_average_1min": (0.1, 0.2),
        "data": "on_road (on_road)",
        "settings": {"exact": entry(0.1, exact), "near": entry(0.04, near), "far": entry(0.02, far)},
    }
    assert largest_gap(results["settings"]["near"], results["settings"]["exact"]) == pytest.approx(0.003)
    speed, scored = bench_tables(results)
    assert [row[0] for row in speed.rows] == ["exact", "near", "far"]
    assert speed.rows[2][1] == pytest.approx(50)  # fps of a 20 ms frame
    verdict = [c.name for c in scored.columns].index("within tolerance")
    assert [row[verdict] for row in scored.rows] == ["yes", "yes", "no"]  # far: recall 0.02 off
    # with seed means, the change carries both settings' errors in quadrature
    se = {"accuracy": 0.001, "recall": 0.003, "precision": 0.004, "f1": 0.002}
    with_errors = {k: dict(v, scores_se=se) for k, v in results["settings"].items()}
    assert largest_gap_error(with_errors["far"], with_errors["exact"]) == pytest.approx(0.003 * 2**0.5)
    assert largest_gap_error(with_errors["exact"], with_errors["exact"]) is None
    # a mean and its error are one cell, rounded to the error, which the rounding check reads
    text = bench_tables(dict(results, settings=with_errors))[1].to_markdown()
    far_row = next(line for line in text.splitlines() if line.startswith("| far |"))
    assert "| 0.930 +- 0.003 |" in far_row and f"| {round_to_uncertainty(0.02, 0.003 * 2**0.5)} |" in far_row
    assert "its SE" not in text and overstated(text) == []
    assert cv2.imread(str(plot_bench(results, tmp_path / "b.png"))) is not None
    unscored = dict(results, settings={k: dict(v, scores=None) for k, v in results["settings"].items()})
    assert len(bench_tables(unscored)) == 1


def test_detector_bench_sequence_tables_give_the_two_core_bound_and_the_main_thread():
    from polarwater_experiments.bench_detector import sequence_tables

    stages = {"decode": 0.025, "refine": 0.008, "classify": 0.012}
    entry = {
        "frames": 18,
        "view": "1280x720",
        "seeded": 3,
        "frame_s": 0.05,
        "frame_cpu_s": 0.06,
        "main_cpu_s": 0.028,
        "two_core_s": 0.03,  # half the process's CPU time: above the main thread's and the reader's
        "stages_s": {"decode": 0.001, "refine": 0.009, "classify": 0.013},
        "stages_cpu_s": stages,
        "rescored_fraction": 0.02,
    }
    wall, cpu = sequence_tables({"cpus": 2, "load_average_1min": (0.5, 0.6), "sequences": {"on_road": entry}})
    names = [c.name for c in wall.columns]
    row = wall.rows[0]
    assert row[names.index("fps bound on 2 cores")] == pytest.approx(1 / 0.03)
    assert row[names.index("speed-up to target")] == pytest.approx(1.5)
    assert "rendered 1280x720 sequences" in wall.caption
    cpu_names = [c.name for c in cpu.columns]
    assert cpu.rows[0][cpu_names.index("main thread")] == pytest.approx(28.0)
    assert cpu.rows[0][cpu_names.index("decode")] == pytest.approx(25.0)
