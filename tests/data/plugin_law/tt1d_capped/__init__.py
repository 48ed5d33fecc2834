"""The polar law with a speed cap of its own table: a law brought from outside.

Selected by ``ib.law = "capped_polar"``; its table ``[capped_polar]`` has one key,
``v_cap_mps``. It delegates to the package's polar law and caps the forward speed.
"""

from dataclasses import dataclass, field

import numpy as np

from tt1d_ctrl.components.polar import COMPONENT as POLAR
from tt1d_ctrl.components.polar import PolarLaw
from tt1d_ctrl.contracts import LawSpec
from tt1d_ctrl.params import check_fields, key


@dataclass(frozen=True, slots=True)
class CapParams:
    """``v_cap``: the largest forward speed commanded (m/s)."""

    v_cap: float = field(default=0.12, metadata=key("v_cap_mps", "m/s", gt=0))

    def __post_init__(self) -> None:
        check_fields(self, "capped_polar.")


class CappedPolar:
    """The polar law, its ``v`` clipped to ``[-v_cap, v_cap]``."""

    def __init__(self, params: CapParams, ctx) -> None:
        self.inner = PolarLaw(ctx.table, ctx)  # [ib]: its rate, tau, gains
        self.heading = self.inner.heading  # camera 1's heading, as the polar law's
        self.cap = params.v_cap

    def step(self, k, t, m):
        v, omega = self.inner.step(k, t, m)
        return np.array([min(max(v, -self.cap), self.cap), omega])

    def coast(self, odometry, periods):
        self.inner.coast(odometry, periods)


COMPONENT = LawSpec(
    name="capped_polar",
    label="capped polar law",
    make=CappedPolar,
    params=CapParams,
    reads=POLAR.reads,
    rules=POLAR.rules,
    verdicts=POLAR.verdicts,
    scheme="ib",
    columns=POLAR.columns,
    variant=lambda sc: "capped polar",
    chattering_note=POLAR.chattering_note,
)
