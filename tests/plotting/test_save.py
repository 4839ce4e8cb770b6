"""save_figure: format by suffix, atomic writes, clear errors; figures never touch pyplot."""

from __future__ import annotations

import subprocess
import sys

import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from ballbotnav.errors import ArtifactError, ConfigError
from ballbotnav.plotting import FIGURE_FORMATS, save_figure
from ballbotnav.plotting.axes import figure_and_axes, new_figure

MIN_BYTES = 1000
"""A saved figure with a line, labels and a title is larger than this."""

MAGIC = {
    ".png": (b"\x89PNG\r\n\x1a\n",),
    ".pdf": (b"%PDF",),
    ".svg": (b"<?xml", b"<svg"),
}


def _figure():
    figure = new_figure((3.0, 2.0))
    ax = figure.add_subplot()
    ax.plot([0.0, 1.0, 2.0], [0.0, 1.0, 0.5])
    ax.set_xlabel("t [s]")
    ax.set_title("a line")
    return figure


@pytest.mark.parametrize("suffix", sorted(MAGIC))
def test_saved_file_has_the_format_of_its_suffix(tmp_path, suffix: str) -> None:
    target = tmp_path / f"figure{suffix}"
    written = save_figure(_figure(), target)
    assert written == target
    data = target.read_bytes()
    assert data.startswith(MAGIC[suffix]), data[:16]
    assert len(data) > MIN_BYTES
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name], "temporary file left behind"


def test_suffix_is_case_insensitive_and_overwrites(tmp_path) -> None:
    target = tmp_path / "figure.PNG"
    target.write_bytes(b"old")
    save_figure(_figure(), target)
    assert target.read_bytes().startswith(MAGIC[".png"][0])


@pytest.mark.parametrize("name", ["figure.jpg", "figure", "figure.png.txt"])
def test_unknown_suffix_is_a_config_error_naming_the_file(tmp_path, name: str) -> None:
    with pytest.raises(ConfigError, match="unknown figure format") as info:
        save_figure(_figure(), tmp_path / name)
    assert name in str(info.value)
    assert "\n" not in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_missing_folder_and_folder_target_are_artifact_errors(tmp_path) -> None:
    with pytest.raises(ArtifactError, match="does not exist"):
        save_figure(_figure(), tmp_path / "missing" / "figure.png")
    (tmp_path / "folder.png").mkdir()
    with pytest.raises(ArtifactError, match="is a folder"):
        save_figure(_figure(), tmp_path / "folder.png")


def test_failed_write_leaves_no_file(tmp_path) -> None:
    class Broken(Exception):
        pass

    figure = _figure()

    def fail(*args, **kwargs):
        raise Broken

    figure.savefig = fail  # type: ignore[method-assign]
    with pytest.raises(Broken):
        save_figure(figure, tmp_path / "figure.png")
    assert list(tmp_path.iterdir()) == []


def test_formats_table_matches_the_documented_suffixes() -> None:
    assert FIGURE_FORMATS == {".png": "png", ".svg": "svg", ".pdf": "pdf"}


def test_figures_have_an_agg_canvas() -> None:
    assert isinstance(_figure().canvas, FigureCanvasAgg)


@pytest.mark.slow
def test_importing_and_plotting_never_loads_pyplot() -> None:
    code = (
        "import sys\n"
        "import numpy as np\n"
        "import ballbotnav.plotting as p\n"
        "from ballbotnav.plotting.axes import new_figure\n"
        "f = new_figure(); f.add_subplot().plot([0, 1]); f.canvas.draw()\n"
        "print('matplotlib.pyplot' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_plots_into_a_subfigure_return_the_top_level_figure() -> None:
    figure = new_figure()
    sub = figure.subfigures(1, 2)[1]
    ax = sub.add_subplot()
    assert figure_and_axes(ax)[0] is figure
