r"""CorridorAnt: ContinuingAnt between two infinitely long walls (paper section 5).

## Description
The paper's *corridor Ant*: :class:`~wrappers.tasks.locomotion.ContinuingAnt` (Ant-v5 without the
healthy bonus, reset penalty 50) inside a corridor. Two walls run along the forward (x) axis,
one on each side of the start, at y = +1 m and y = −1 m. They are MuJoCo planes, which collide
as half-spaces: they extend without end along x and z, so no part of the ant can pass them (they
are drawn as translucent bands 1 m high, endless along x). They mimic the spatial limits of
learning on a real robot. The model, ``corridor_ant.xml`` (Gymnasium's
``ant.xml`` plus the two walls ``wall_left`` and ``wall_right``), ships inside the package in
``wrappers/assets``.

Without time-based resets the ant often ends up pressed against a wall and stops moving its
joints for long stretches; rolling onto its back brings the torso below 0.3 m, which is the
state-based reset of ContinuingAnt (torso height outside (0.3, 2.0), as in the authors' code).

## Action and observation spaces
Those of Ant-v5: ``Box(-1, 1, (8,), float32)`` hip and ankle torques, and ``Box(-inf, inf,
(105,), float64)`` (torso height and orientation, joint angles, velocities and the external
contact forces ``cfrc_ext``, which include the walls' pushes). The torso's x and y are not in the
observation, as in Ant-v5.

## Rewards
As ContinuingAnt: ``reward = ẋ_torso − 0.5·‖a‖² − 5e-4·‖clip(cfrc_ext)‖² − 50 · 1[fell]``
(Ant-v5's forward, control and contact terms; no healthy bonus). ``info["original_reward"]`` is
Ant-v5's reward of the step (healthy bonus included); the parts are in ``reward_forward``,
``reward_ctrl``, ``reward_contact``, ``reward_survive``, ``reward_healthy_removed`` and
``reward_reset_penalty``.

## Starting state and resets
Ant-v5's start: the standing pose at the origin, midway between the walls, with uniform noise of
±0.1 on positions and Gaussian noise of 0.1 on velocities. A fall (torso height outside
(0.3, 2.0), which includes lying on its back) returns ``terminated=True``; the reset that
follows puts the ant back at the start pose. ``CorridorAnt-reset`` also resets every 1000 steps
(``truncated``); ``CorridorAnt-noreset`` never.

## Arguments
| Parameter         | Default              | Description                                   |
|-------------------|----------------------|-----------------------------------------------|
| ``reset_penalty`` | 50.0                 | subtracted on the step that falls             |
| ``healthy_z_range``| (0.3, 2.0)          | torso heights inside which the ant is healthy |
| ``xml_file``      | ``corridor_ant.xml`` | MuJoCo model (walls included)                 |
| other arguments   | —                    | passed to Gymnasium's ``AntEnv``              |

## Version history
* v0 (sb3-continuing 0.1.0): first version, from Gymnasium ``Ant-v5``.

>>> from wrappers import make_env
>>> env = make_env("CorridorAnt-noreset")
>>> obs, info = env.reset(seed=0)
>>> obs.shape
(105,)
"""

from __future__ import annotations

from typing import Any

from wrappers.registry import TaskSpec, asset_path, register_task
from wrappers.tasks.locomotion import ANT_HEALTHY_Z_RANGE, ContinuingAnt

__all__ = ["WALL_Y", "CorridorAnt"]

#: Distance (m) of each wall from the start, along y.
WALL_Y = 1.0


class CorridorAnt(ContinuingAnt):
    """ContinuingAnt between two infinitely long walls at y = ±1 m.

    :param reset_penalty: subtracted on the step that falls.
    :param healthy_z_range: torso heights inside which the ant is healthy.
    :param xml_file: MuJoCo model; defaults to the shipped ``corridor_ant.xml``.
    :param kwargs: passed to Gymnasium's ``AntEnv``.
    """

    def __init__(
        self,
        reset_penalty: float = 50.0,
        healthy_z_range: tuple[float, float] = ANT_HEALTHY_Z_RANGE,
        xml_file: str | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            reset_penalty=reset_penalty,
            healthy_z_range=healthy_z_range,
            xml_file=xml_file if xml_file is not None else asset_path("corridor_ant.xml"),
            **kwargs,
        )


register_task(
    TaskSpec(
        name="CorridorAnt",
        make=CorridorAnt,
        reset_period=1000,
        base_task="Ant-v5",
        paper_name="corridor Ant",
        reset_penalty=50.0,
    )
)
