"""Files a run writes: ``summary.json`` and the time-major ``trajectory.csv``."""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from tt1d_ctrl.assembly.components import law_of
from tt1d_ctrl.conventions import TENSOR_LABELS
from tt1d_ctrl.sim.simulation import SimulationResult

__all__ = [
    "load_run",
    "trajectory_table",
    "write_arrays",
    "write_run",
    "write_summary",
    "write_trajectory",
]


def trajectory_table(res: SimulationResult) -> tuple[list[str], np.ndarray]:
    """Column names and rows (one per control step, and the end) of ``trajectory.csv``.

    Row ``k`` is step ``k``: its time and the pose there, the command and what the
    law logged. A last row holds the pose where the run ended (``t = n`` periods,
    the pose the summary's final errors and envelope read; the PB estimate there),
    with NaN for what no step made. Angles are converted to degrees here, at the
    output boundary (names ``*_deg``).

    Parameters
    ----------
    res : SimulationResult
        The finished run (n control steps).

    Returns
    -------
    names : list of str
        Column names, each with its unit where it has one (``t_s``, ``x_m``,
        ``phi_deg``, ``v_mps``, ``omega_radps``, the law's own columns
        (:attr:`~tt1d_ctrl.contracts.LawSpec.columns`), ...; the PB estimate columns
        only when the run has an estimate).
    rows : ndarray, shape (n + 1, len(names))
        The values: one row per control step, then the end.
    """
    n = res.u.shape[0]
    poses: dict[str, np.ndarray] = {  # n + 1 rows: the end too
        "t_s": res.t[: n + 1],
        "x_m": res.x[: n + 1, 0],
        "y_m": res.x[: n + 1, 1],
        "phi_deg": np.degrees(res.x[: n + 1, 2]),
    }
    steps: dict[str, np.ndarray] = {  # n rows
        "v_mps": res.u[:, 0],
        "omega_radps": res.u[:, 1],
        **_law_columns(res),
        "phase": res.phase.astype(float),
        "determined": res.determined.astype(float),
    }
    if res.x_hat is not None and res.sigma is not None:
        poses |= {
            "x_hat_m": res.x_hat[: n + 1, 0],
            "y_hat_m": res.x_hat[: n + 1, 1],
            "phi_hat_deg": np.degrees(res.x_hat[: n + 1, 2]),
            "sigma_x_m": res.sigma[: n + 1, 0],
            "sigma_y_m": res.sigma[: n + 1, 1],
            "sigma_phi_deg": np.degrees(res.sigma[: n + 1, 2]),
        }
    steps |= {f"N{label[1:]}": res.N[:, i] for i, label in enumerate(TENSOR_LABELS)}
    end = np.full(len(steps), np.nan)
    step_rows = np.vstack((np.column_stack(list(steps.values())), end))
    names = [*poses, *steps]
    tensor = [k for k in steps if k.startswith("N")]
    order = [*list(poses)[:4], *(k for k in steps if k not in tensor)]
    order += [*list(poses)[4:], *tensor]  # the estimate, then the tensor
    table = np.column_stack((np.column_stack(list(poses.values())), step_rows))
    return order, table[:, [names.index(k) for k in order]]


def _law_columns(res: SimulationResult) -> dict[str, np.ndarray]:
    """What the law logged at each step: its spec's columns, in the file's units.

    NaN at the steps where the law computed none (the image-based laws' bootstrap
    and turn towards the target).
    """
    columns = law_of(res.scenario).columns
    return {c.csv_name: c.to_csv(res.law[:, i]) for i, c in enumerate(columns)}


def write_trajectory(res: SimulationResult, path: Path) -> None:
    """Write ``trajectory.csv`` (header row, then one row per control step).

    Parameters
    ----------
    res : SimulationResult
        The finished run.
    path : pathlib.Path
        Destination CSV file (columns of :func:`trajectory_table`, 9 significant
        digits).
    """
    names, rows = trajectory_table(res)
    np.savetxt(
        path, rows, delimiter=",", header=",".join(names), comments="", fmt="%.9g"
    )


def write_summary(res: SimulationResult, path: Path) -> None:
    """Write ``summary.json``.

    Parameters
    ----------
    res : SimulationResult
        The finished run; its ``summary`` is written.
    path : pathlib.Path
        Destination JSON file.
    """
    path.write_text(json.dumps(res.summary, indent=2) + "\n")


def write_arrays(res: SimulationResult, path: Path) -> None:
    """Write every time-major array of the run to ``arrays.npz`` (SI units, radians).

    Parameters
    ----------
    res : SimulationResult
        The finished run; every ndarray field is written, plus the scene's
        ``landmarks`` (m, 3) in metres.
    path : pathlib.Path
        Destination ``.npz`` file (compressed).
    """
    arrays = {
        f.name: getattr(res, f.name)
        for f in dataclasses.fields(res)
        if isinstance(getattr(res, f.name), np.ndarray)
    }
    arrays["landmarks"] = res.scenario.scene.landmarks()
    np.savez_compressed(path, **arrays)


def write_run(res: SimulationResult, out: Path) -> None:
    """Write a run folder: summary.json, trajectory.csv, arrays.npz, scenario.json.

    ``scenario.json`` is the effective scenario (after command-line overrides) in SI
    units and radians, so that a report can be rebuilt from the folder alone.

    Parameters
    ----------
    res : SimulationResult
        The finished run.
    out : pathlib.Path
        The folder, which must exist; the four files are overwritten.
    """
    write_summary(res, out / "summary.json")
    write_trajectory(res, out / "trajectory.csv")
    write_arrays(res, out / "arrays.npz")
    scenario = dataclasses.asdict(res.scenario)
    (out / "scenario.json").write_text(json.dumps(scenario, indent=2) + "\n")


def load_run(
    folder: Path,
) -> tuple[dict[str, Any], dict[str, Any], dict[str, np.ndarray]]:
    """Read a run folder written by :func:`write_run`.

    Parameters
    ----------
    folder : pathlib.Path
        The run folder.

    Returns
    -------
    summary, scenario, arrays
        The parsed ``summary.json``, ``scenario.json`` (SI units, radians) and the
        arrays of ``arrays.npz``.

    Raises
    ------
    ValueError
        If one of ``summary.json``, ``scenario.json``, ``arrays.npz`` is missing or
        cannot be read (the message names it).
    """
    folder = Path(folder)
    missing = [
        n
        for n in ("summary.json", "scenario.json", "arrays.npz")
        if not (folder / n).is_file()
    ]
    if missing:
        raise ValueError(
            f"{folder} is not a run folder of 'tt1d simulate' "
            f"(missing {', '.join(missing)})"
        )
    parsed = []
    for name in ("summary.json", "scenario.json"):
        try:
            parsed.append(json.loads((folder / name).read_text(encoding="utf-8")))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{folder / name}: not valid JSON ({exc})") from None
    try:
        with np.load(folder / "arrays.npz") as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        where = folder / "arrays.npz"
        raise ValueError(f"{where}: not a NumPy archive ({exc})") from None
    return parsed[0], parsed[1], arrays
