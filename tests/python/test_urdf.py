"""The URDF of the configured arm (``iaac urdf``, the recording's /robot_description), read by
an independent URDF reader (ikpy): its forward kinematics is ``iaac.SrsArm``'s."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from iaac import SrsArm
from iaac.run import config, scene

ikpy_chain = pytest.importorskip("ikpy.chain")


def _arm_model(arm: dict[str, Any]) -> SrsArm:
    tool = np.eye(4)
    tool[2, 3] = arm["tool"]
    return SrsArm(
        arm["base_to_shoulder"],
        arm["shoulder_to_elbow"],
        arm["elbow_to_wrist"],
        arm["wrist_to_flange"],
        tool=tool,
    )


def _chain(path: Path) -> Any:
    with warnings.catch_warnings():
        # ikpy warns about the fixed links it is told to keep inactive.
        warnings.simplefilter("ignore")
        return ikpy_chain.Chain.from_urdf_file(
            str(path),
            base_elements=["base_link"],
            active_links_mask=[False] + [True] * 7 + [False, False],
        )


@pytest.mark.parametrize(
    "arm",
    [
        config.default().to_dict()["arm"],
        # Another arm: every length changed (the URDF follows [arm], not the paper's numbers).
        {
            **config.default().to_dict()["arm"],
            "base_to_shoulder": 0.31,
            "shoulder_to_elbow": 0.42,
            "elbow_to_wrist": 0.27,
            "wrist_to_flange": 0.09,
            "tool": 0.12,
        },
    ],
    ids=["default", "other-lengths"],
)
def test_ikpys_forward_kinematics_of_the_urdf_equals_srsarms(
    tmp_path: Path, arm: dict[str, Any]
) -> None:
    path = tmp_path / "arm.urdf"
    path.write_text(scene.urdf(arm))
    chain = _chain(path)
    assert [link.name for link in chain.links[1:8]] == [f"joint{j}" for j in range(1, 8)]
    model = _arm_model(arm)
    lo = np.radians(arm["lower_deg"])
    hi = np.radians(arm["upper_deg"])
    rng = np.random.default_rng(17)
    worst_p = worst_r = 0.0
    for q in rng.uniform(lo, hi, size=(1000, 7)):
        theirs = chain.forward_kinematics([0.0, *q, 0.0, 0.0])
        ours = model.forward(q)
        worst_p = max(worst_p, float(np.abs(theirs[:3, 3] - ours[:3, 3]).max()))
        worst_r = max(worst_r, float(np.abs(theirs[:3, :3] - ours[:3, :3]).max()))
    assert worst_p < 1e-9, f"tool tip differs by {worst_p} m"
    assert worst_r < 1e-9, f"tool orientation differs by {worst_r}"


def test_the_link_frames_recorded_are_the_urdfs(tmp_path: Path) -> None:
    """/tf's link poses (scene.link_poses) are the URDF's frames for the same joints."""
    arm = config.default().to_dict()["arm"]
    path = tmp_path / "arm.urdf"
    path.write_text(scene.urdf(arm))
    chain = _chain(path)
    q = np.random.default_rng(3).uniform(-2.0, 2.0, size=(50, 7))
    rot, pos = scene.link_poses(arm, q)
    for i, row in enumerate(q):
        frames = chain.forward_kinematics([0.0, *row, 0.0, 0.0], full_kinematics=True)
        # ikpy's frame k is after its link k: base_link, link1 … link7, flange, tool.
        for k in range(len(scene.LINKS)):
            np.testing.assert_allclose(frames[k][:3, 3], pos[i, k], atol=1e-12)
            np.testing.assert_allclose(frames[k][:3, :3], rot[i, k], atol=1e-12)


def test_iaac_urdf_prints_the_configured_arm_and_refuses_a_bad_config(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "iaac", "urdf"], capture_output=True, text=True, check=False
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout == scene.urdf(config.default().to_dict()["arm"])
    bad = tmp_path / "bad.toml"
    bad.write_text("[arm]\nshoulder_to_elbow = -1.0\n")
    r = subprocess.run(
        [sys.executable, "-m", "iaac", "urdf", "--config", str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "shoulder_to_elbow" in lines[0], r.stderr
    assert "Traceback" not in r.stderr
