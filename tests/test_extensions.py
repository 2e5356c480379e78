"""The compiled extensions are built wherever the install found a C compiler.

Each has a fallback (the penalty's numpy block recursion, the nonlinear car's RK4 in
Python, the CSV writer's % formatting) that gives the same numbers, slower; a failed build
must not pass unnoticed as the slow fallback. Set ROAD_ENV_NO_COMPILER=1 where the
fallback is meant.
"""

import os
import shutil
import sysconfig

import pytest

from road_env import csv_format, interleaved, switched
from road_env.plants import nonlinear_quarter_car


@pytest.mark.parametrize("module, built, fallback", [
    ("road_env._recursion", interleaved.AVAILABLE, "the numpy block recursion, 2.5x slower"),
    ("road_env._quarter_car", nonlinear_quarter_car.COMPILED, "the Python RK4, 150x slower"),
    ("road_env._quarter_car (switched)", switched.COMPILED,
     "the switched predictor in Python, 600x slower"),
    ("road_env._csvformat", csv_format.AVAILABLE, "the % formatting, 10x slower")])
def test_the_extension_is_built_where_a_compiler_is(module, built, fallback):
    if os.environ.get("ROAD_ENV_NO_COMPILER") == "1":
        pytest.skip("ROAD_ENV_NO_COMPILER=1")
    compiler = (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(compiler) is None:
        pytest.skip(f"no C compiler ({compiler}) here: {fallback} runs")
    assert built, (
        f"{compiler} is here but {module} did not build ({fallback} runs instead): "
        "reinstall with `python -m pip install -e . -v` to see why, or set "
        "ROAD_ENV_NO_COMPILER=1")
