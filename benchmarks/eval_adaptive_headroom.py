"""How much can adapting the gains win on the comparison's held-out changing drives?

Every gain of a fine log grid is held over every held-out changing drive of the default
comparison problem (body sensor; ``optimizers.adaptive.AdaptiveTest``, the drives the
adaptive table scores on), and the window penalties are kept. Then, with hindsight:

* the best static gains of the grid (one pair for every drive);
* the best gains per window (switching costs nothing: a bound of any policy);
* the best gains per segment (one road class and speed each);
* the best gains per condition (road class x 3 speed bins, across drives), which a
  policy that knew the condition exactly could at most reach with static gains per cell.

Run:  PYTHONPATH=$PWD python benchmarks/eval_adaptive_headroom.py [--drives 8]
          [--classes ABCD] [--per-decade 2] [--reference G,H]
(8 drives x 143 gains: about 10 s on one core; ``--per-decade 4``, 525 gains, 40 s.)
``--reference`` adds the window penalty of given static gains (the comparison's best static
row, say) and each bound against it.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import road_env
from optimizers.adaptive import AdaptiveTest
from optimizers.problem import ProblemSettings, single_threaded_blas

#: The grid's span (decades of G and H): the gains the default problems' optima span.
G_DECADES = (-1.5, 3.5)
H_DECADES = (-1.5, 4.5)
SPEED_BINS = (12.0, 20.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drives", type=int, default=8)
    parser.add_argument("--classes", default="ABCD", help="ISO 8608 classes of the drives")
    parser.add_argument("--per-decade", type=int, default=2, help="grid points per decade")
    parser.add_argument("--reference", default=None, metavar="G,H",
                        help="static gains to state the bounds against as well")
    args = parser.parse_args()
    axes = [np.logspace(low, high, round((high - low) * args.per_decade) + 1)
            for low, high in (G_DECADES, H_DECADES)]
    reference = (None if args.reference is None
                 else np.array([float(v) for v in args.reference.split(",")]))
    single_threaded_blas()
    settings = ProblemSettings(sensors="sprung", randomisation=road_env.Randomisation(
        road_classes=tuple(args.classes)))
    test = AdaptiveTest(settings, args.drives)
    grid = np.array([[g, h] for g in axes[0] for h in axes[1]])
    if reference is not None:
        grid = np.vstack([grid, reference])
    started = time.perf_counter()
    penalties, conditions = [], []
    for i, seed in enumerate(test.seeds):
        penalties.append(test.grid_penalties(grid, seed))
        drive = test.env.drive  # the drive of this seed (the grid's last reset)
        starts = (np.arange(test.env.n_windows) + 1) * test.env.window_s  # after the lead-in
        segment = np.searchsorted(drive.segment_starts, starts, side="right") - 1
        conditions.append([(segment[w], drive.classes[segment[w]],
                            int(np.digitize(drive.segment_speeds[segment[w]], SPEED_BINS)))
                           for w in range(test.env.n_windows)])
        print(f"drive {i + 1}/{len(test.seeds)}: {len(grid)} gains in "
              f"{time.perf_counter() - started:.0f} s", flush=True)
    p = np.array(penalties)  # (drives, gains, windows)
    static = p.mean(axis=(0, 2))
    best = int(np.argmin(static))
    n = p.shape[0] * p.shape[2]
    per_window = p.min(axis=1).mean()
    per_segment = sum(p[d][:, [w for w, c in enumerate(conds) if c[0] == s]].mean(axis=1).min()
                      * sum(c[0] == s for c in conds)
                      for d, conds in enumerate(conditions) for s in {c[0] for c in conds}) / n
    cells: dict[tuple[str, int], list[np.ndarray]] = {}
    for d, conds in enumerate(conditions):
        for w, (_, road_class, speed_bin) in enumerate(conds):
            cells.setdefault((road_class, speed_bin), []).append(p[d][:, w])
    per_condition = sum(np.array(v).mean(axis=0).min() * len(v) for v in cells.values()) / n
    print(f"\nclasses {args.classes}, {args.drives} drives x {test.duration:g} s, "
          f"{len(grid)} grid gains")
    print(f"best static gains of the grid: G {grid[best][0]:.4g}, H {grid[best][1]:.4g}, "
          f"window penalty {static[best]:.5f}")
    if reference is not None:
        print(f"reference static gains: G {reference[0]:.4g}, H {reference[1]:.4g}, window "
              f"penalty {static[-1]:.5f}")
    for name, value in (("per window", per_window), ("per segment", per_segment),
                        ("per condition", per_condition)):
        against = ("" if reference is None else
                   f"; {100 * (1 - value / static[-1]):.1f} % below the reference")
        print(f"hindsight best {name:<14} {value:.5f}  ({100 * (1 - value / static[best]):.1f} "
              f"% below the best static gains{against})")
    print("\nper condition (class, speed bin <12 / 12-20 / >20 m/s): windows, best gains, "
          "penalty, the static pair's")
    for key in sorted(cells):
        v = np.array(cells[key]).mean(axis=0)
        k = int(np.argmin(v))
        print(f"  {key}: {len(cells[key]):3d}  G {grid[k][0]:8.4g} H {grid[k][1]:8.4g}  "
              f"{v[k]:.4f}  {v[best]:.4f}")


if __name__ == "__main__":
    main()
