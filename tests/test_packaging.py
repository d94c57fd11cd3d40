"""The wheel installs everything under the one name ``apfnav`` (issue: installed
names): it sits beside a distribution that owns a top-level ``robot`` package.

Builds the wheel, lists it, and installs it with Robot Framework into a fresh
virtual environment: both work afterwards.
"""

from __future__ import annotations

import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                    "-w", str(out), str(ROOT)], check=True, capture_output=True)
    return next(out.glob("apfnav-*.whl"))


@pytest.mark.slow
def test_the_wheel_has_only_apfnav_at_the_top(wheel):
    with zipfile.ZipFile(wheel) as z:
        tops = {n.split("/")[0] for n in z.namelist()}
        names = set(z.namelist())
    tops = {t for t in tops if not t.endswith(".dist-info")}
    assert tops == {"apfnav"}
    for pkg in ("robot", "bridge", "nav", "tracking"):
        assert f"apfnav/{pkg}/__init__.py" in names
    assert "apfnav/robot/urdf/kobuki.urdf" in names


@pytest.mark.slow
def test_installs_beside_robot_framework(wheel, tmp_path):
    env = tmp_path / "env"
    venv.EnvBuilder(with_pip=True, system_site_packages=True).create(env)
    py = env / "bin" / "python"
    pip = [str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check"]
    subprocess.run([*pip, "robotframework"], check=True, capture_output=True)
    subprocess.run([*pip, "--no-deps", str(wheel)], check=True, capture_output=True)
    rf = subprocess.run([str(env / "bin" / "robot"), "--version"], capture_output=True,
                        text=True)
    assert "Robot Framework" in rf.stdout + rf.stderr, rf.stderr  # still its own 'robot'
    ok = subprocess.run([str(py), "-c",
                         "import robot, apfnav.robot.odometry as o, apfnav.nav.grid;"
                         "print(robot.__file__, o.__file__)"],
                        capture_output=True, text=True, cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    robot_file, odo_file = ok.stdout.split()
    assert "site-packages/robot/" in robot_file and "site-packages/apfnav/robot/" in odo_file
