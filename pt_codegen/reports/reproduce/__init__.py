"""``pt-codegen reproduce``: the paper's comparisons (section 4) made with the generated code.

:mod:`.run` makes the runs (scheme lists are data), :mod:`.claims` checks the paper's claims
with fixed rules, :mod:`.report` writes the Markdown report, the metrics JSON and the figures
(:mod:`.figures`); :mod:`.paper` holds the paper's numbers.
"""
from __future__ import annotations

from pathlib import Path

from pt_codegen.reports.reproduce.run import Config, Results, quick_config, run_all


def reproduce(out_dir: str | Path, config: Config | None = None, progress: bool = True) -> tuple[Results, dict[str, Path]]:
    """Make every run of ``config`` (default: the full reproduction) and write the outputs into
    ``out_dir``, which is checked and locked first (:func:`~pt_codegen.codegen.outfolder.output_folder`:
    only a new, empty or pt-codegen folder)."""
    from pt_codegen.codegen.outfolder import output_folder
    from pt_codegen.reports.reproduce.report import write

    with output_folder(out_dir, "--out") as out:
        res = run_all(config or Config(), progress=progress)
        return res, write(res, out)


__all__ = ["Config", "Results", "quick_config", "reproduce", "run_all"]
