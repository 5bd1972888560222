"""The forecasts-in-the-loop report: each forecaster in the predictive planner's loop, per scene.

Writes ``forecast_in_loop.md`` and one JSON file per (scene, forecaster) cell under
``forecast_in_loop_cells/`` in ``--out``. Finished cells are kept, so an interrupted run resumes;
``--render-only`` rebuilds the markdown from the cells.

Example:
    python benchmarks/forecast_in_loop.py --out docs/results --episodes 200 --jobs 2
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from crowdnav_geo.policies.forecast_report import (
    DEFAULT_SEED,
    FORECASTERS,
    SCENES,
    render_report,
    run_report,
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--out",
        default="crowdgeo-output",
        help="folder for forecast_in_loop.md and its cells (docs/results refreshes the docs)",
    )
    parser.add_argument(
        "--scenes",
        nargs="+",
        default=[s.key for s in SCENES],
        choices=[s.key for s in SCENES],
        help="scenes to run",
    )
    parser.add_argument(
        "--forecasters", nargs="+", default=list(FORECASTERS), help="forecasters to run"
    )
    parser.add_argument("--episodes", type=int, default=200, help="test episodes per cell")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help="first test seed")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes, one core each")
    parser.add_argument("--render-only", action="store_true", help="only rebuild the markdown")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    out = Path(args.out)
    cells = out / "forecast_in_loop_cells"
    if not args.render_only:
        # the cheapest informative cells first: gnn and none, then the rest
        order = sorted(args.forecasters, key=lambda f: (f not in ("gnn", "none"), f))
        for forecaster in order:
            for path in run_report(
                cells, args.scenes, [forecaster], args.episodes, args.seed, jobs=args.jobs
            ):
                print(f"wrote {path}", flush=True)
            (out / "forecast_in_loop.md").write_text(render_report(cells) + "\n")
    (out / "forecast_in_loop.md").parent.mkdir(parents=True, exist_ok=True)
    (out / "forecast_in_loop.md").write_text(render_report(cells) + "\n")
    print(f"wrote {out / 'forecast_in_loop.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
