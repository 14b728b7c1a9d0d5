"""ament_python package qarm_ehgo: a QArm digital twin and the EHGO controller."""

import os
import sys
import sysconfig
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "qarm_ehgo"
# Gymnasium >= 1.0 loads no plugins: this .pth in site-packages registers qarm_ehgo/QArmTrack-v0 when
# gymnasium is imported (ehgo_control/experiment/gym_registration.py). Where the prefix's
# site-packages is not a site directory (a colcon install), it is inert.
SITE_PACKAGES = os.path.relpath(sysconfig.get_path("purelib"), sys.prefix)
EXECUTABLES = ["qarm_sim", "qarm_hil", "ehgo_controller", "trajectory", "recorder", "closed_loop", "foxglove_live"]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["qarm_ros", "qarm_ros.*", "qarm_sim", "qarm_sim.*", "ehgo_control",
                                    "ehgo_control.*"]),
    package_data={"qarm_sim": ["models/*.xml", "models/*.urdf"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/robustness", glob("config/robustness/*.yaml")),
        (f"share/{PACKAGE}/config/tuning", glob("config/tuning/*.yaml")),
        (f"share/{PACKAGE}/config/foxglove", glob("config/foxglove/*.json")),
        (f"share/{PACKAGE}/urdf", ["qarm_sim/models/qarm.urdf"]),
        # ros2 run looks for <prefix>/lib/<package>/<executable>; pip ignores
        # install_scripts, so the launchers travel as data files.
        (f"lib/{PACKAGE}", [f"scripts/{exe}" for exe in EXECUTABLES]),
        (SITE_PACKAGES, ["resource/qarm_ehgo_gym.pth"]),
    ],
    install_requires=["setuptools"],
    entry_points={"pytest11": ["qarm_ehgo = ehgo_control.testing.plugin"],
                  "gymnasium.envs": ["qarm_ehgo = ehgo_control.experiment.gym_registration:register"]},
    zip_safe=False,
    maintainer="qarm_ehgo developers",
    maintainer_email="qarm-ehgo@example.org",
    description="MuJoCo digital twin of the Quanser QArm and a robust EHGO output-feedback controller",
    license="BSD-3-Clause",
    tests_require=["pytest"],
)
