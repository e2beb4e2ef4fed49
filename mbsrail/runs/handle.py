"""A run as the API returns it (:class:`Run`): time, named channels with units, summary, and
:meth:`Run.save` to write the run folder as the command line does."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mbsrail.core.channels import unit_of
from mbsrail.core.results import RunResult, Status
from mbsrail.outputs.run_folder import open_run_dir, write_run
from mbsrail.outputs.summary import Summary
from mbsrail.scene.schema import Scene, SceneError


@dataclass
class Run:
    """A finished (or failed, or interrupted) run: time, named channels with units, summary."""

    scene: Scene
    result: RunResult
    summary: Summary
    model: Any = None

    @property
    def t(self) -> np.ndarray:
        return self.result.t

    @property
    def status(self) -> Status:
        return self.result.status

    @property
    def message(self) -> str:
        return self.result.message

    @property
    def ok(self) -> bool:
        return self.result.ok

    @property
    def channels(self) -> dict[str, np.ndarray]:
        return self.result.channels

    def __getitem__(self, channel: str) -> np.ndarray:
        try:
            return self.result.channels[channel]
        except KeyError:
            some = ", ".join(list(self.result.channels)[:6])
            raise KeyError(f"no channel '{channel}'; channels are e.g. {some}, ...") from None

    def __contains__(self, channel: str) -> bool:
        return channel in self.result.channels

    def unit(self, channel: str) -> str:
        return unit_of(channel)

    def to_dataframe(self):
        """The channels as a pandas DataFrame indexed by time t [s]."""
        import pandas as pd  # lazy: pandas 480 ms at import (tools/import_costs.py)

        return pd.DataFrame(self.result.channels, index=pd.Index(self.result.t, name="t"))

    def save(self, run_dir: str | Path, overwrite: bool = False) -> dict[str, Path]:
        """Write the run folder as the command line does (summary.json, timeseries, resolved scene,
        figure, report.html; locked, each file atomically), but without ``run.mcap``: the command
        writes its log while the run goes, and a finished Run holds no log. A folder that holds another run is
        refused (:class:`~mbsrail.outputs.run_folder.RunFolderError`, an input error) unless ``overwrite``.
        Returns the paths."""
        if not isinstance(run_dir, (str, Path)):
            raise SceneError(f"run_dir: a folder path, got {type(run_dir).__name__} {run_dir!r:.60}")
        d = open_run_dir(Path(run_dir), self.scene.name, overwrite=overwrite, option="run_dir",
                         overwrite_option="overwrite=True")
        return write_run(d, self.scene, self.result, self.summary)
