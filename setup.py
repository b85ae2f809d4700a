"""ament_python package reachable_space_ros (see package.xml for the ROS dependencies)."""
from glob import glob
from pathlib import Path

from setuptools import Extension, find_packages, setup

PACKAGE = "reachable_space_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    # The dense bounded simplex behind the ICHM support queries (core/lp_backends.py "native").
    ext_modules=[
        Extension(
            f"{PACKAGE}.core._simplex",
            sources=[f"{PACKAGE}/core/_simplex.c", f"{PACKAGE}/core/_ichm.c",
                     f"{PACKAGE}/core/_clip.c"],
            depends=[f"{PACKAGE}/core/_ichm.h", f"{PACKAGE}/core/_clip.h"],
            extra_compile_args=["-std=c99"],
        )
    ],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (
            f"share/{PACKAGE}/config",
            glob("config/*.yaml") + glob("config/*.rviz") + glob("config/*.json"),
        ),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        # The bundled recorded bags (the demo's input, test fixtures).
        *[
            (f"share/{PACKAGE}/{d}", glob(f"{d}/*"))
            for d in sorted(glob("bags/*"))
            if Path(d).is_dir()
        ],
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="reachable_space_ros maintainers",
    maintainer_email="maintainers@reachable-space-ros.dev",
    description=("Live reachable-space polytopes of robot arms (Skuric et al. 2022) "
                 "for ROS 2 Jazzy."),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "reachable_space_node = reachable_space_ros.ros.node:main",
            "reachable-space = reachable_space_ros.cli.main:main",
        ],
    },
)
