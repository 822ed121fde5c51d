"""How tight `Arm.reach` is: the farthest TCP distance from `Arm.base` over random configurations.

Run: `.venv/bin/python benchmarks/reach_bound.py --samples 20000`
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from jaxgrasp.robots import load_robot
from jaxgrasp.robots.loader import robot_xml_path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["ur5", "yumi"])
    parser.add_argument("--samples", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for name in args.robots:
        robot = load_robot(name)
        model = mujoco.MjModel.from_xml_path(str(robot_xml_path(name)))
        data = mujoco.MjData(model)
        rng = np.random.default_rng(args.seed)
        for arm in robot.arms:
            lo, hi = (np.asarray(bound)[list(arm.q_indices)] for bound in (robot.q_min, robot.q_max))
            farthest = 0.0
            for _ in range(args.samples):
                data.qpos[:] = np.asarray(robot.qpos_home)
                data.qpos[list(arm.qpos_indices)] = rng.uniform(lo, hi)
                mujoco.mj_kinematics(model, data)
                farthest = max(farthest, float(np.linalg.norm(data.site_xpos[arm.tcp_site] - np.asarray(arm.base))))
            print(
                f"{name} {arm.name}: reach bound {arm.reach:.4f} m, farthest of {args.samples} random "
                f"configurations {farthest:.4f} m ({farthest / arm.reach:.2%} of the bound)"
            )


if __name__ == "__main__":
    main()
