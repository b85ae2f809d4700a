"""ament_python package reachable_space_ros (see package.xml for the ROS dependencies)."""
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
from glob import glob
from pathlib import Path

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext

PACKAGE = "reachable_space_ros"


def _rollout_extension() -> list[Extension]:
    """The compiled rollout kernel (core/_rollout.cpp), header-only against Pinocchio.

    Headers: the ``pin`` wheel's cmeel prefix (Pinocchio and boost) and ``cmeel-eigen`` (Eigen),
    found on sys.path, or the include directories in RSR_PINOCCHIO_INCLUDE (os.pathsep-separated),
    or a ROS install's (AMENT_PREFIX_PATH, /usr/include/eigen3). Without them the extension is
    skipped with a warning and core/rollout.py runs its Python loop (test_core_rollout_kernel.py
    then fails).
    """
    extra = [d for d in os.environ.get("RSR_PINOCCHIO_INCLUDE", "").split(os.pathsep) if d]
    ament = [str(Path(p) / "include") for p in os.environ.get("AMENT_PREFIX_PATH", "").split(
        os.pathsep) if p]
    roots = (extra + [str(Path(p) / "cmeel.prefix" / "include") for p in sys.path if p]
             + ament + ["/usr/include"])
    incs: list[str] = []
    for want in ("pinocchio/config.hpp", "boost/variant.hpp", "Eigen/Core"):
        hit = next((r for r in roots for sub in ("", "eigen3")
                    if (Path(r) / sub / want).is_file()), None)
        if hit is None:
            print(f"warning: {want} not found: the compiled rollout kernel is not built",
                  file=sys.stderr)
            return []
        inc = str(Path(hit) / "eigen3") if (Path(hit) / "eigen3" / want).is_file() else hit
        if inc not in incs:
            incs.append(inc)
    return [Extension(
        f"{PACKAGE}.core._rollout",
        sources=[f"{PACKAGE}/core/_rollout.cpp"],
        include_dirs=incs,
        language="c++",
        # The definitions of Pinocchio's CMake target; no PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION:
        # every template is instantiated here (no link against libpinocchio, hidden symbols).
        define_macros=[("BOOST_MPL_LIMIT_LIST_SIZE", "30"), ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
                       ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
                       ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"), ("NDEBUG", None)],
        extra_compile_args=["-std=c++17", "-O2", "-g0", "-ffp-contract=off", "-fvisibility=hidden",
                            "-fvisibility-inlines-hidden", "-Wno-deprecated-declarations"],
        extra_link_args=["-Wl,-Bsymbolic"],
    )]


class CachedBuildExt(build_ext):
    """``build_ext`` that reuses the C++ kernel compiled from identical inputs.

    Compiling ``_rollout.cpp`` (Pinocchio's templates) takes minutes; every venv, worktree and
    colcon workspace built from the same source, headers, compiler and flags produces the same
    object. The cache key hashes exactly those (never a path); entries live in RSR_BUILD_CACHE
    (default ``$XDG_CACHE_HOME/reachable_space_ros/build``), ``RSR_BUILD_CACHE=off`` disables it.
    The plain C modules compile in seconds and are always built.
    """

    _HEADERS = ("pinocchio/config.hpp", "Eigen/src/Core/util/Macros.h", "boost/version.hpp")

    def _key(self, ext: Extension) -> str:
        h = hashlib.sha256()
        for src in ext.sources:
            h.update(Path(src).read_bytes())
        for want in self._HEADERS:  # the library versions, as their headers state them
            hit = next((Path(d) / want for d in ext.include_dirs if (Path(d) / want).is_file()),
                       None)
            h.update(hit.read_bytes() if hit else b"-")
        cc, ld = list(self.compiler.compiler_so), list(self.compiler.linker_so)
        version = subprocess.run([cc[0], "--version"], capture_output=True, text=True).stdout
        h.update(repr((cc, ld, version, ext.define_macros, ext.extra_compile_args,
                       ext.extra_link_args, sysconfig.get_config_var("EXT_SUFFIX"))).encode())
        return h.hexdigest()[:32]

    def build_extension(self, ext: Extension) -> None:
        where = os.environ.get("RSR_BUILD_CACHE", "")
        if ext.language != "c++" or where == "off":
            super().build_extension(ext)
            return
        cache = Path(where) if where else Path(
            os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / PACKAGE / "build"
        hit = cache / f"{ext.name}-{self._key(ext)}{sysconfig.get_config_var('EXT_SUFFIX')}"
        out = Path(self.get_ext_fullpath(ext.name))
        if hit.is_file():
            out.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(hit, out)
            print(f"{ext.name}: reused {hit} (same source, headers, compiler, flags)")
            return
        super().build_extension(ext)
        try:  # atomically, so a concurrent build never reads half a file
            cache.mkdir(parents=True, exist_ok=True)
            tmp = hit.with_name(f"{hit.name}.{os.getpid()}.tmp")
            shutil.copyfile(out, tmp)
            os.replace(tmp, hit)
        except OSError as exc:
            print(f"warning: kernel build cache not written: {exc}", file=sys.stderr)


def _c_extensions() -> list[Extension]:
    """The native modules in C, one per job, each its Python binding (<name>_module.c) and its
    algorithm (<name>.c); _buffer.c (argument checks) is compiled into each, and the shared
    incremental 3-D hull (_hull3.c) into _ichm, _clip and _outer.

    - ``_simplex``: the dense bounded simplex behind the ICHM support queries
      (core/lp_backends.py "native"), with a C API (_simplex_api.h) for ``_ichm``;
    - ``_ichm``: the C ICHM and the hull mesh (core/ichm.py, core/hull.py), its LPs solved on
      ``_simplex``'s Solvers through that API (imported when ``_ichm`` is);
    - ``_clip``: the exact clipping by planes (core/clipping.py);
    - ``_outer``: the outer bound's arc covers and convex hulls (core/outer.py);
    - ``_terms``: the linear model's per-state arithmetic, one point's terms and the constraints
      in y (core/state_terms.py, core/formulation.py).
    """
    core = f"{PACKAGE}/core"

    def ext(name: str, headers: list[str], shared: tuple[str, ...] = ()) -> Extension:
        return Extension(
            f"{PACKAGE}.core.{name}",
            sources=[f"{core}/{name}_module.c", f"{core}/{name}.c", f"{core}/_buffer.c",
                     *[f"{core}/{c}" for c in shared]],
            depends=[f"{core}/{h}" for h in ["_buffer.h", *headers]],
            extra_compile_args=["-std=c99"],
        )

    return [ext("_simplex", ["_simplex.h", "_simplex_api.h"]),
            ext("_ichm", ["_ichm.h", "_hull3.h", "_simplex.h", "_simplex_api.h"], ("_hull3.c",)),
            ext("_clip", ["_clip.h", "_hull3.h"], ("_hull3.c",)),
            ext("_outer", ["_outer.h", "_hull3.h"], ("_hull3.c",)),
            ext("_terms", ["_terms.h"])]


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    # the node's Fast DDS profile (ros/fastdds.py), read next to its module
    package_data={f"{PACKAGE}.ros": ["fastdds.xml"]},
    cmdclass={"build_ext": CachedBuildExt},
    ext_modules=[
        *_c_extensions(),
        # The CDR writer of ros/cdr.py and the markers' and /tf's per-tick helpers (plain C;
        # -ffp-contract=off: the same floating-point operations as the numpy code it replaces).
        Extension(
            f"{PACKAGE}.ros._cdr",
            sources=[f"{PACKAGE}/ros/_cdr.c"],
            extra_compile_args=["-std=c99", "-O2", "-ffp-contract=off"],
        ),
        # The batched rollout with sensitivities behind core/rollout.py (Pinocchio, C++).
        *_rollout_extension(),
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
