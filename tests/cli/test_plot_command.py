"""``ballbotnav plot`` draws every artifact kind of the small pipeline (file type and size, not pixels)."""

from __future__ import annotations

from pathlib import Path

import pytest

EXIT_USER_ERROR = 2
MIN_FIGURE_BYTES = 5_000
MAGIC = {".png": b"\x89PNG", ".pdf": b"%PDF", ".svg": b"<?xml", ".gif": b"GIF8"}


@pytest.fixture(scope="module")
def run_log(small_library) -> Path:
    from ballbotnav.cli.app import main

    _, graph = small_library
    tree = graph.parent / "tree_plot.h5"
    run = graph.parent / "run_plot.h5"
    for args in (["plan", str(graph), "--goal", "2,2", "-o", str(tree)],
                 ["simulate", str(tree), "--start", "3,2", "-o", str(run)]):
        with pytest.raises(SystemExit) as exit_info:
            main(args)
        assert exit_info.value.code in (0, None)
    return run


@pytest.mark.parametrize(
    ("artifact", "suffix", "extra"),
    [
        ("primitives", ".png", ()),
        ("verified", ".svg", ("--policy", "move_x1")),
        ("library", ".pdf", ()),
        ("graph", ".png", ()),
        ("graph", ".png", ("--kind", "library")),
        ("tree_plot", ".png", ()),
        ("run_plot", ".png", ()),
        ("run_plot", ".png", ("--kind", "angles")),
        ("run_plot", ".gif", ()),
    ],
)
def test_every_kind_draws(run_cli, small_pipeline, run_log: Path, tmp_path: Path, artifact: str, suffix: str,
                          extra: tuple[str, ...]) -> None:
    output = tmp_path / f"figure{suffix}"
    result = run_cli("plot", small_pipeline.folder / f"{artifact}.h5", "-o", output, *extra)
    assert result.code == 0, result.stderr
    data = output.read_bytes()
    assert data.startswith(MAGIC[suffix]) and len(data) > MIN_FIGURE_BYTES


def test_graph_artifact_draws_the_graph(run_cli, small_pipeline, run_log: Path, tmp_path: Path) -> None:
    from ballbotnav.stages.figures import KINDS

    assert KINDS["graph"][0] == "graph", "plot graph.h5 draws the graph, not the library"
    output = tmp_path / "graph.svg"
    result = run_cli("plot", small_pipeline.folder / "graph.h5", "-o", output)
    assert result.code == 0, result.stderr
    assert output.read_bytes().startswith(MAGIC[".svg"]) and output.stat().st_size > MIN_FIGURE_BYTES


def test_wrong_kind_and_format_exit_2(run_cli, small_pipeline, tmp_path: Path) -> None:
    result = run_cli("plot", small_pipeline.primitives, "--kind", "angles", "-o", tmp_path / "x.png")
    assert result.code == EXIT_USER_ERROR and "--kind angles" in result.stderr
    result = run_cli("plot", small_pipeline.primitives, "-o", tmp_path / "x.bmp")
    assert result.code == EXIT_USER_ERROR and ".bmp" in result.stderr
    result = run_cli("plot", small_pipeline.verified, "--policy", "warp", "-o", tmp_path / "x.png")
    assert result.code == EXIT_USER_ERROR and "warp" in result.stderr
