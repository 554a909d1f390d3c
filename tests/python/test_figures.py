"""plots/make_figures.py read through matplotlib's objects, not its pixels:
every panel says what it shows and in which unit, NEES is on a linear axis
with its band shaded, estimators differ by more than colour, and legends are
words rather than the design document's tags.

Needs only the command: BIASREG_PROGRAM the built `biasreg`, BIASREG_SOURCE_DIR
the repository."""
import importlib.util
import json
import os
import re
import subprocess

import pytest
from matplotlib.collections import PolyCollection
from matplotlib.container import BarContainer

SOURCE = os.environ["BIASREG_SOURCE_DIR"]
PROGRAM = os.environ["BIASREG_PROGRAM"]

# What may stand in a label's brackets as its unit (the first item before a
# comma or semicolon).
UNITS = {"m", "km", "s", "mrad", "deg", "m/km", "m/NM", "m/s", "mrad/s", "m²", "scans",
         "dimensionless", "ratio", "%", "km, azimuthal equidistant"}
# Tags of docs/DESIGN.md a legend may carry only in brackets beside words.
TAG = re.compile(r"\b[MGECBPXST]\d+\b")

# Small runs of each kind of figure: the paper form, a paper-form sweep, a
# general run in the plane, one on the earth and a general sweep.
RUNS = {"paper": ("paper.toml", 20), "sweep": ("sweep_gps.toml", 10), "atc": ("atc.toml", 10),
        "earth": ("croatia.toml", 3), "general_sweep": ("sweep_bearing_no_reference.toml", 5)}


def load_make_figures():
    spec = importlib.util.spec_from_file_location(
        "make_figures", os.path.join(SOURCE, "plots", "make_figures.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module", params=sorted(RUNS))
def drawn(request, tmp_path_factory):
    config, trials = RUNS[request.param]
    out = tmp_path_factory.mktemp("figures") / request.param
    subprocess.run([PROGRAM, "run", os.path.join(SOURCE, "configs", config), "--trials", str(trials),
                    "--threads", "2", "--out", str(out)], check=True, capture_output=True)
    figures = load_make_figures().figures(str(out))
    assert figures, f"no figures from {config}"
    summary = json.load(open(out / "summary.json"))
    estimators = list(dict.fromkeys(name for s in summary["scenarios"] for name in s["estimators"]))
    yield request.param, figures, estimators
    import matplotlib.pyplot as plt
    for _, fig in figures:
        plt.close(fig)


def panels(figures):
    for stem, fig in figures:
        for ax in fig.axes:
            if ax.axison and ax.get_visible():
                yield stem, ax


def has_unit(label):
    groups = re.findall(r"\(([^()]*)\)|\[([^\[\]]*)\]", label)
    return any(re.split(r"[,;]", a or b)[0].strip() in UNITS or (a or b).strip() in UNITS
               for a, b in groups)


def categorical(axis):
    """Ticks named in words (a bar per radar and bias), not numbers."""
    texts = [re.sub(r"\$[^$]*\$", "", t.get_text()) for t in axis.get_ticklabels()]
    return any(re.search(r"[A-Za-z]", text) for text in texts)


def estimator_lines(ax, estimators):
    """The lines labelled with an estimator's name ("ekf", "ekf, mean over
    trials", "ekf (off the top, ...)"), as (name, line)."""
    found = []
    for line in ax.get_lines():
        label = line.get_label()
        names = [n for n in estimators if label == n or label.startswith((n + " ", n + ","))]
        if names:
            found.append((max(names, key=len), line))
    return found


def test_every_panel_has_labelled_axes_with_units(drawn):
    _, figures, _ = drawn
    for stem, ax in panels(figures):
        for name, axis, label in (("x", ax.xaxis, ax.get_xlabel()), ("y", ax.yaxis, ax.get_ylabel())):
            assert label.strip(), f"{stem}: '{ax.get_title()}' has no {name} label"
            if not categorical(axis):
                assert has_unit(label), f"{stem}: '{ax.get_title()}' {name} label '{label}' has no unit"


def test_angles_are_not_in_radians(drawn):
    _, figures, _ = drawn
    for stem, ax in panels(figures):
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            assert "(rad)" not in label and "(rad/s)" not in label, f"{stem}: {label}"


def test_nees_is_linear_with_a_shaded_band(drawn):
    _, figures, estimators = drawn
    seen = 0
    for stem, ax in panels(figures):
        if "NEES" not in ax.get_ylabel():
            continue
        seen += 1
        assert ax.get_yscale() == "linear", f"{stem}: NEES on a {ax.get_yscale()} axis"
        bands = [c for c in ax.collections if isinstance(c, PolyCollection)
                 and "band" in c.get_label()]
        assert bands, f"{stem}: no shaded chi-square band"
        low, high = ax.get_ylim()
        band = bands[0].get_paths()[0].vertices[:, 1]
        assert low <= band.min() and band.max() <= high, f"{stem}: the band is outside the axis"
        assert band.max() > 0.15 * high, f"{stem}: the band is squashed at the bottom"
        for _, line in estimator_lines(ax, estimators):
            y = line.get_ydata().astype(float)
            if (y > high).any():
                assert "off the top" in line.get_label(), \
                    f"{stem}: {line.get_label()} leaves the axis without saying so"
    assert seen, "no NEES panel"


def test_estimators_differ_by_line_style_and_marker(drawn):
    _, figures, estimators = drawn
    drawn_names = set()
    for stem, ax in panels(figures):
        lines = estimator_lines(ax, estimators)
        drawn_names.update(name for name, _ in lines)
        looks = {}
        for name, line in lines:
            look = (line.get_linestyle(), line.get_marker())
            assert look[1] not in (None, "None", "", " "), f"{stem}: {name} has no marker"
            assert looks.setdefault(name, look) == look, f"{stem}: {name} drawn two ways"
        assert len(set(looks.values())) == len(looks), \
            f"{stem}: '{ax.get_title()}' repeats a (line style, marker) pair: {looks}"
        bars = [c for c in ax.containers if isinstance(c, BarContainer)]
        if len(bars) > 1:
            hatches = [c.patches[0].get_hatch() for c in bars]
            assert len(set(hatches)) == len(hatches), f"{stem}: bars told apart by colour only"
    assert drawn_names == set(estimators), f"estimators without a line: {set(estimators) - drawn_names}"


def test_legends_are_words_and_tags_only_beside_them(drawn):
    _, figures, _ = drawn
    for stem, ax in panels(figures):
        legend = ax.get_legend()
        if legend is None:
            continue
        for text in legend.get_texts():
            label = text.get_text()
            outside = re.sub(r"\([^()]*\)", "", label)
            assert not TAG.search(outside), f"{stem}: bare tag in legend '{label}'"
            if TAG.search(label):
                assert re.search(r"[A-Za-z]{4,}", TAG.sub("", outside)), \
                    f"{stem}: legend '{label}' has a tag and no words"


def test_moments_name_each_moment(drawn):
    _, figures, _ = drawn
    labels = {text.get_text() for stem, ax in panels(figures) if "moments" in stem
              for text in ax.get_legend().get_texts()}
    if not labels:
        pytest.skip("the moments are drawn for the paper form alone")
    for words in ("Monte Carlo", "model (mean, M1)", "model (covariance, M2)",
                  "conditional model (mean, M3)", "conditional model (covariance, M4)"):
        assert any(label.startswith(words) for label in labels), f"no legend '{words}'"
