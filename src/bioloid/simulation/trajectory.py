"""The trajectory of a simulated (or real) run: the one result type plots and I/O consume."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bioloid.errors import InputError
from bioloid.units import FloatArray


@dataclass(frozen=True)
class Trajectory:
    """Time histories of a run, SI, in the thesis's joint convention.

    Attributes
    ----------
    t
        Sample times (s), shape (N,).
    q, qd
        Joint angles (rad; q1 absolute from +x, the others relative) and rates (rad/s),
        shape (N, n).
    u
        Torques applied at the actuated joints (N·m), shape (N, l).
    u_cmd
        Torques the controller asked for (N·m), shape (N, l).
    joint_names
        Names of the n joints.
    actuated
        Which of the n joints are actuated.
    qpos
        Optional full MuJoCo ``qpos`` per sample (for rendering), shape (N, nq).
    robot
        The robot's name (``"gymnast"``, ``"humanoid"``) or model path.
    meta
        Free-form metadata: scenario, controller, seed, configuration, version.
    """

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    u: FloatArray
    u_cmd: FloatArray
    joint_names: tuple[str, ...]
    actuated: tuple[bool, ...]
    qpos: FloatArray | None = None
    robot: str = "gymnast"
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n_t = np.asarray(self.t).shape[0]
        for name in ("q", "qd", "u", "u_cmd"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.ndim != 2 or arr.shape[0] != n_t:
                raise InputError(f"trajectory {name} must have shape (N={n_t}, k), got {arr.shape}")
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "t", np.asarray(self.t, dtype=float))

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    def to_csv(self, path: str | Path) -> Path:
        """Write the trajectory as CSV (header ``t, q_<joint>…, qd_<joint>…, u_…, ucmd_…``).

        The file is written atomically: on failure no partial file is left and any earlier
        file at ``path`` is kept. Metadata go in a ``.json`` file beside it.
        """
        from bioloid.io import atomic_write_text  # the package's one atomic writer

        path = Path(path)
        act = [nm for nm, a in zip(self.joint_names, self.actuated, strict=True) if a]
        header = (
            ["t"]
            + [f"q_{nm}" for nm in self.joint_names]
            + [f"qd_{nm}" for nm in self.joint_names]
            + [f"u_{nm}" for nm in act]
            + [f"ucmd_{nm}" for nm in act]
        )
        data = np.column_stack([self.t, self.q, self.qd, self.u, self.u_cmd])
        lines = [",".join(header)]
        lines += [",".join(f"{v:.9g}" for v in row) for row in data]
        atomic_write_text(path, "\n".join(lines) + "\n")
        meta = {
            "robot": self.robot,
            "joint_names": list(self.joint_names),
            "actuated": list(self.actuated),
            **self.meta,
        }
        atomic_write_text(path.with_suffix(".json"), json.dumps(meta, indent=2, default=str) + "\n")
        return path

    @classmethod
    def from_csv(cls, path: str | Path) -> Trajectory:
        """Read a trajectory written by :meth:`to_csv`."""
        path = Path(path)
        try:
            with open(path, newline="", encoding="utf-8") as fh:
                rows = list(csv.reader(fh))
        except FileNotFoundError:
            raise InputError(f"trajectory file {path} does not exist") from None
        if len(rows) < 2:
            raise InputError(f"trajectory file {path} has no samples")
        header = rows[0]
        names = tuple(h[2:] for h in header if h.startswith("q_"))
        act_names = [h[2:] for h in header if h.startswith("u_")]
        arr = np.array(rows[1:], dtype=float)
        n, l_in = len(names), len(act_names)
        meta: dict[str, Any] = {}
        side = path.with_suffix(".json")
        if side.exists():
            meta = json.loads(side.read_text(encoding="utf-8"))
        robot = str(meta.pop("robot", "gymnast"))
        meta.pop("joint_names", None)
        meta.pop("actuated", None)
        return cls(
            t=arr[:, 0],
            q=arr[:, 1 : 1 + n],
            qd=arr[:, 1 + n : 1 + 2 * n],
            u=arr[:, 1 + 2 * n : 1 + 2 * n + l_in],
            u_cmd=arr[:, 1 + 2 * n + l_in : 1 + 2 * n + 2 * l_in],
            joint_names=names,
            actuated=tuple(nm in act_names for nm in names),
            robot=robot,
            meta=meta,
        )
