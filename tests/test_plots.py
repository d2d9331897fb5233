"""Figures 7 and 8 through scripts/make_figures.py: PNG files written, panels labelled with units."""

from __future__ import annotations

import hashlib
import importlib.util
import json
from pathlib import Path

import pytest

from planar_biped.config import DEFAULT
from planar_biped.errors import ParameterError
from planar_biped.experiments import load_setup, push_run
from planar_biped.provenance import provenance, read
from planar_biped.robots import BIPED7_FAMILY
from planar_biped.viz.figures import figure_push, save_gait_figures

_SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "make_figures.py"


@pytest.fixture(scope="module")
def make_figures():
    """The script as a module (scripts/ is not a package)."""
    spec = importlib.util.spec_from_file_location("make_figures", _SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def setup():
    return load_setup()


def _png(path: Path) -> bool:
    return path.stat().st_size > 10_000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _labels(fig) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes]


def _assert_panels(fig) -> None:
    ylabels = _labels(fig)
    assert len(fig.axes) == 4
    assert "CoP" in ylabels[0] and "[m]" in ylabels[0]
    assert "p1" in ylabels[1] and "[m]" in ylabels[1]
    assert "p2_dot" in ylabels[2] and "[-]" in ylabels[2]
    assert "[rad]" in ylabels[3] and "log scale" in ylabels[3] and fig.axes[3].get_yscale() == "log"
    assert fig.axes[3].get_xlabel() == "time t [s]"
    # Panel (a) carries the foot edges and the QP margin: heel, toe and both margin lines.
    biped, _ = load_setup()
    levels = {round(line.get_ydata()[0], 6) for line in fig.axes[0].get_lines() if len(set(line.get_ydata())) == 1}
    for y in (biped.foot.heel_x, biped.foot.toe_x, biped.foot.heel_x + 0.01, biped.foot.toe_x - 0.01):
        assert round(y, 6) in levels


def test_push_figure(make_figures, setup, tmp_path):
    biped, family = setup
    fig, summary = make_figures.push_figure(tmp_path, biped, family, forces=(300.0,), name="push.png")
    assert _png(tmp_path / "push.png")
    _assert_panels(fig)
    assert "300 N" in fig.get_suptitle() and "recovered" in fig.get_suptitle()
    assert summary["force_N"] == 300.0 and summary["recovered"]
    assert summary["pace_peak"] > 1.0  # a forward push speeds the pace up
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "push" in legend and "touchdowns" in legend


def test_figures_record_what_made_them(setup, tmp_path):
    """The PNG's metadata holds the provenance: the given one, or by default that of the objects drawn."""
    biped, family = setup
    result = push_run(300.0, "both", biped=biped, family=family)
    given = provenance(DEFAULT, biped, family, "rigid", command=["make_figures.py", "--set", "x=1"])
    figure_push(biped, family, result, tmp_path / "given.png", provenance=given)
    assert read(tmp_path / "given.png") == json.loads(json.dumps(given))
    figure_push(biped, family, result, tmp_path / "default.png")
    record = read(tmp_path / "default.png")
    assert record["family"]["sha256"] == hashlib.sha256(BIPED7_FAMILY.read_bytes()).hexdigest()
    assert record["config"]["control"]["cop_margin"] == DEFAULT.control.cop_margin and record["command"] is None
    for name in ("fig4_gaits.png", "fig5_joint_surface.png", "fig6_interpolation.png"):
        assert name in {p.name for p in save_gait_figures(biped, family, tmp_path, given)}
        assert read(tmp_path / name) == read(tmp_path / "given.png")


def test_push_figure_falls_back_to_a_recovered_force(make_figures, setup, tmp_path):
    """A force 'both' cannot recover is replaced by the next one, and the title says so."""
    biped, family = setup
    fig, summary = make_figures.push_figure(tmp_path, biped, family, forces=(3000.0, 300.0), name="push.png")
    assert summary["force_N"] == 300.0 and summary["requested_force_N"] == 3000.0
    assert not summary["tried"][0]["recovered"]
    assert "3000 N is not" in fig.get_suptitle()


def test_hole_figure(make_figures, setup, tmp_path):
    biped, family = setup
    fig, summary = make_figures.hole_figure(tmp_path, biped, family, n_steps=5, name="hole.png")
    assert _png(tmp_path / "hole.png")
    _assert_panels(fig)
    p1_legend = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert any("target" in t for t in p1_legend) and any("instant" in t for t in p1_legend)
    assert summary["reference"]["p1_target_m"] == pytest.approx(family.p1_star + 0.10)


def test_push_figure_needs_a_log(setup, tmp_path):
    biped, family = setup
    result = push_run(100.0, biped=biped, family=family, keep_log=False)
    with pytest.raises(ParameterError, match="keep_log"):
        figure_push(biped, family, result, tmp_path / "x.png")
