"""The files of a ballbar test: checked before the test runs, written after it.

outputs = ballbar_outputs("ballbar_pole-placement_50mm", [0.01, 0.03], force=False)
result = ballbar_test(...); plots, rrd = outputs.write(result)

``plots`` and ``rrd`` are a path (a PNG prefix, a recording), None for the
default one in a new folder of this run, ``logs/ballbar/<time>/`` (named by
the test's stem), or False for none.
Every given path is checked first (folder, name length, an existing file
without ``force``, ``RERUN=off`` when a recording is asked); the default
folder is made only after every other check, so a refused input leaves
nothing behind.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from twin.errors import arg
from twin.io import Planned, check_distinct, check_output_path, new_run_folder
from twin.iso230.plots import plot_paths, write_plots

LOG_FOLDER = Path("logs")


@dataclass(frozen=True)
class BallbarOutputs:
    """The checked output paths of a ballbar test: two PNGs per feed (or none) and a recording (or none)."""

    plots: tuple[tuple[Path, Path], ...] | None
    rrd: Path | None

    def write(self, result) -> tuple[list[Path], Path | None]:
        """Write the pictures and the recording of ``result``; returns the PNGs written and the recording."""
        written = write_plots(result, None, paths=self.plots) if self.plots is not None else []
        if self.rrd is not None:
            from twin.iso230.recording import write_ballbar_recording

            write_ballbar_recording(self.rrd, result)
        return written, self.rrd


def _checked_plots(prefix, feeds_m_s: Sequence[float | None], force: bool) -> tuple[tuple[Path, Path], ...]:
    paths = tuple(plot_paths(prefix, feeds_m_s))
    for pair in paths:
        for p in pair:
            check_output_path(p, force=force, what="plot")
    return paths


def _planned(plots, rrd: Path | None, given_plots: bool, given_rrd: bool) -> list[Planned]:
    """Every file of the test as :func:`twin.io.check_distinct` plans them (a repeated feed makes two alike)."""
    planned = [Planned(rrd, "recording", arg("rrd") if given_rrd else None, given=given_rrd)] if rrd is not None else []
    for polar, diagnosis in plots or ():
        for p, what in ((polar, "polar plot"), (diagnosis, "diagnosis chart")):
            planned.append(Planned(p, what, arg("plots") if given_plots else None))
    return planned


def ballbar_outputs(stem: str, feeds_m_s: Sequence[float | None], *, plots: str | Path | bool | None = None,
                    rrd: str | Path | bool | None = None, force: bool = False,
                    run_folder: Callable[[], Path] | None = None) -> BallbarOutputs:
    """Check every output of a test before it runs (see the module notes); the default folder is made last.

    ``run_folder()`` makes and returns the folder of the default outputs (default: a new
    ``logs/ballbar/<time>/``, :func:`twin.io.new_run_folder`); it is called only when a default is asked for,
    after every other check. Any two outputs on one file (a repeated feed, ``rrd`` onto one of the plots) are
    refused in one sentence (:func:`twin.io.check_distinct`).
    """
    if rrd is not False:
        from twin.recording.core import check_recording_enabled

        check_recording_enabled()
    rrd_path = check_output_path(rrd, force=force, what="recording") if rrd not in (None, False, True) else None
    plot_set = _checked_plots(plots, feeds_m_s, force) if plots not in (None, False, True) else None
    pending = LOG_FOLDER / "ballbar" / "<this run>"
    default_rrd = rrd_path is None and rrd is not False
    default_plots = plot_set is None and plots is not False
    check_distinct(_planned(plot_set if not default_plots else plot_paths(pending / stem, feeds_m_s),
                            rrd_path if not default_rrd else pending / f"{stem}.rrd",
                            given_plots=not default_plots, given_rrd=not default_rrd))
    if default_rrd or default_plots:
        folder = (run_folder or (lambda: new_run_folder(LOG_FOLDER / "ballbar")))()
        if default_rrd:
            rrd_path = folder / f"{stem}.rrd"
        if default_plots:
            plot_set = tuple(plot_paths(folder / stem, feeds_m_s))
    return BallbarOutputs(plots=plot_set, rrd=rrd_path)
