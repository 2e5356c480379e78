"""What importing the package costs: the runtime must stay on numpy and scipy."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_import_pulls_in_neither_plotting_nor_control_nor_torch():
    # python-control imports matplotlib.pyplot (0.4 s); it is needed only by to_control().
    code = ("import sys, road_env, road_env.runtime; "
            "print(sorted(m for m in ('control', 'matplotlib', 'torch', 'stable_baselines3') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True, timeout=120)
    assert out.stdout.strip() == "[]"


def test_to_control_still_works_after_a_plain_import():
    code = ("import road_env; m = road_env.quarter_car_model(road_env.THESIS_CAR, 'both'); "
            "print(type(m.to_control()).__name__)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True, timeout=120)
    assert out.stdout.strip() == "StateSpace"
