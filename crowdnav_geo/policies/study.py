"""The navigation study: every planner (and shipped agent) x forecaster on the anchors' protocols.

``python -m crowdnav_geo.policies.study [--episodes 500] [--only KEY ...] [--report-only]`` runs
the cells that are not finished, in priority order, one process, and regenerates
``docs/results/navigation.md`` and ``navigation.png`` from every cell result present. Each cell
(``<column>__<policy>__<forecaster>``) keeps its per-episode summaries in
``docs/results/navigation/<cell>.json``, rewritten atomically every ``--chunk`` episodes, so an
interrupted run resumes where it stopped and a later run with more ``--episodes`` extends it.
Episodes of every cell use the same seeds, 10000, 10001, ... (the protocols' fixed test sets).

Planners that ignore forecasts (``goal``, ``orca``, ``social_force``) act identically whatever the
forecaster, so they run once, with ``none``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crowdnav_geo.envs.metrics import aggregate_episodes, json_ready, paired_outcomes
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.policies.evaluation import (
    INTERVAL_COLUMNS,
    evaluate_policy,
    format_cell,
    with_intervals,
)

#: Bumped when a cell's numbers change meaning; cells of another version are run again.
#: 2: intrusion against the true future (CrowdNav++'s test metric); MPC velocity blend 3.2 s.
STUDY_VERSION = 2
RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
CELL_DIR = RESULTS / "navigation"
FIRST_SEED = 10_000
#: column name -> env id
COLUMNS = {
    "CrowdNav": "CrowdGeo-CrowdNav-v0",
    "CrowdNav++": "CrowdGeo-CrowdNavPP-v0",
    "Replay zara1": "CrowdGeo-Replay-v0",
}
FORECASTERS = ("none", "constant_velocity", "gnn", "oracle")
FORECAST_PLANNERS = ("predictive", "mpc", "mpc_intrusion")
REACTIVE_PLANNERS = ("orca", "social_force", "goal")

#: The anchors' published test results (500 episodes each), with their sources.
ANCHORS = [
    (
        "CrowdNav",
        "SARL (CrowdNav)",
        "0.99 success, 0.01 collision, 10.55 s (invisible robot, 5 ORCA humans)",
        "Chen et al., ICRA 2019, arXiv:1809.08835, Table I",
    ),
    (
        "CrowdNav",
        "ORCA as the robot (CrowdNav)",
        "0.43 success, 0.57 collision, 10.86 s",
        "Chen et al., ICRA 2019, arXiv:1809.08835, Table I",
    ),
    (
        "CrowdNav++",
        "GST predictor + attention graph (CrowdNav++), humans not randomised",
        "0.92 success, 0.07 collision, 0.00 timeout, 15.42 s, intrusion 4.23 %",
        "Shuijing725/CrowdNav_Prediction_AttnGraph trained_models/GST_predictor_non_rand/test/"
        "test_41200.pt.log (commit c24d1ed)",
    ),
    (
        "CrowdNav++",
        "GST predictor + attention graph (CrowdNav++), humans randomised",
        "0.88 success, 0.12 collision, 0.00 timeout, 14.14 s, intrusion 8.35 %",
        "same repository, trained_models/GST_predictor_rand/test/test_41665.pt.log (c24d1ed)",
    ),
    (
        "CrowdNav++",
        "ORCA as the robot (CrowdNav++), humans randomised",
        "0.69 success, 0.29 collision, 0.02 timeout, 14.77 s, intrusion 19.61 %",
        "same repository, trained_models/ORCA_no_rand/test/test_00000.pt.log (commit 5b9760a)",
    ),
]


@dataclass(frozen=True)
class Cell:
    """One study cell: a policy with a forecaster on a column's env id."""

    column: str
    policy: str  # a planner name or an agent folder name under agents/
    forecaster: str
    agent: bool = False

    @property
    def key(self) -> str:
        """File-name key ``<env id>__<policy>__<forecaster>``."""
        return f"{COLUMNS[self.column]}__{self.policy}__{self.forecaster}"

    @property
    def label(self) -> str:
        """Row label."""
        return f"{self.policy} + {self.forecaster}"


def shipped_agents() -> list[tuple[str, str, str]]:
    """(folder name, env id, forecaster) of every agent card under agents/ on a study column."""
    from crowdnav_geo.policies.training import AGENTS_DIR

    found = []
    for card_path in sorted(AGENTS_DIR.glob("*/card.json")):
        card = json.loads(card_path.read_text(encoding="utf-8"))
        if card.get("env_id") in COLUMNS.values() and card.get("forecaster"):
            found.append((card_path.parent.name, card["env_id"], card["forecaster"]))
    return found


def all_cells() -> list[Cell]:
    """Every cell, in the order they run: cheap and decisive ones first.

    The protocols' reactive planners; at 20 humans both forecast-using planners with gnn, then the
    predictive planner with every forecaster; the gnn and none rows at 5 humans; the remaining
    oracle and constant-velocity rows; the replay column. Shipped agents come first.
    """
    protocols = ("CrowdNav++", "CrowdNav")
    cells = [Cell(c, p, "none") for c in protocols for p in REACTIVE_PLANNERS]
    first = ("gnn", "none")
    cells += [Cell("CrowdNav++", p, "gnn") for p in FORECAST_PLANNERS]
    cells += [Cell("CrowdNav++", "predictive", f) for f in ("none", "constant_velocity", "oracle")]
    for column in protocols:
        cells += [Cell(column, p, f) for f in first for p in FORECAST_PLANNERS]
    for column in protocols:
        rest = [f for f in FORECASTERS if f not in first]
        cells += [Cell(column, p, f) for f in rest for p in FORECAST_PLANNERS]
    cells = list(dict.fromkeys(cells))  # each cell once, first position kept
    replay = "Replay zara1"
    cells += [Cell(replay, p, "none") for p in REACTIVE_PLANNERS]
    cells += [Cell(replay, p, f) for f in FORECASTERS for p in FORECAST_PLANNERS]
    agents = [
        Cell(column, name, forecaster, agent=True)
        for name, env_id, forecaster in shipped_agents()
        for column, column_id in COLUMNS.items()
        if column_id == env_id
    ]
    return agents + cells


def selected_cells(cells: Sequence[Cell], only: Sequence[str] | None) -> list[Cell]:
    """The cells whose key starts with one of the ``only`` prefixes (all of them for None)."""
    if only is None:
        return list(cells)
    return [cell for cell in cells if any(cell.key.startswith(prefix) for prefix in only)]


def load_cell(cell: Cell) -> dict[str, Any] | None:
    """The stored result of ``cell``, or None."""
    path = CELL_DIR / f"{cell.key}.json"
    if not path.exists():
        return None
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    if data.get("version") != STUDY_VERSION:
        return None  # measured with older metrics or planners: run again
    return data


def run_cell(cell: Cell, episodes: int, chunk: int) -> dict[str, Any]:
    """Run (or extend) ``cell`` to ``episodes`` episodes, saving after every ``chunk``."""
    import torch

    torch.set_num_threads(1)
    stored = load_cell(cell) or {"per_episode": [], "seconds": 0.0}
    per_episode: list[dict[str, Any]] = stored["per_episode"]
    seconds = float(stored.get("seconds", 0.0))
    while len(per_episode) < episodes:
        count = min(chunk, episodes - len(per_episode))
        start = time.perf_counter()
        result = evaluate_policy(
            cell.policy,
            COLUMNS[cell.column],
            episodes=count,
            seed=FIRST_SEED + len(per_episode),
            forecaster=cell.forecaster,
        )
        seconds += time.perf_counter() - start
        per_episode += [json_ready(e) for e in result["per_episode"]]
        stored = {
            "version": STUDY_VERSION,
            "column": cell.column,
            "env_id": COLUMNS[cell.column],
            "policy": cell.policy,
            "agent": cell.agent,
            "forecaster": cell.forecaster,
            "first_seed": FIRST_SEED,
            "episodes": len(per_episode),
            "seconds": seconds,
            "metrics": json_ready(with_intervals(aggregate_episodes(per_episode))),
            "per_episode": per_episode,
        }
        atomic_write_json(CELL_DIR / f"{cell.key}.json", stored)
        print(f"{cell.key}: {len(per_episode)}/{episodes} episodes ({seconds:.0f} s)", flush=True)
    return stored


#: The study's columns: the evaluation table's.
REPORT_COLUMNS = INTERVAL_COLUMNS


def column_table(column: str, cells: Sequence[Cell]) -> list[str]:
    """Markdown lines of one column's table (rows present only)."""
    lines = [
        "| Policy + forecaster | Episodes | " + " | ".join(t for _, t, _ in REPORT_COLUMNS) + " |",
        "|---|---" + "|---" * len(REPORT_COLUMNS) + "|",
    ]
    missing = []
    for cell in cells:
        if cell.column != column:
            continue
        data = load_cell(cell)
        if data is None:
            missing.append(cell.label)
            continue
        metrics = dict(data["metrics"])
        row = [format_cell(metrics, key, fmt) for key, _, fmt in REPORT_COLUMNS]
        lines.append(f"| {cell.label} | {data['episodes']} | " + " | ".join(row) + " |")
    if missing:
        lines += ["", "Not run: " + ", ".join(missing) + "."]
    return lines


def forecaster_plot(cells: Sequence[Cell], path: Path) -> bool:
    """Bar chart of what each forecaster buys per forecast-using planner; False if no data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = (
        ("success_rate", "success"),
        ("collision_rate", "collision"),
        ("intrusion_ratio", "intrusion"),
        ("nav_time", "nav. time [s]"),
    )
    rows = []
    for column in COLUMNS:
        for planner in FORECAST_PLANNERS:
            values = {}
            for forecaster in FORECASTERS:
                data = load_cell(Cell(column, planner, forecaster))
                if data is not None:
                    values[forecaster] = data["metrics"]
            if len(values) > 1:
                rows.append((f"{planner}, {column}", values))
    if not rows:
        return False
    figure, axes = plt.subplots(len(rows), len(keys), figsize=(12, 2.4 * len(rows)), squeeze=False)
    for r, (title, values) in enumerate(rows):
        names = [f for f in FORECASTERS if f in values]
        for c, (key, label) in enumerate(keys):
            ax = axes[r][c]
            heights = [values[n].get(key) for n in names]
            heights = [math.nan if h is None else h for h in heights]
            ax.bar(range(len(names)), heights, color="tab:blue")
            if key in ("success_rate", "collision_rate"):
                ci = [values[n].get(key.replace("_rate", "_ci")) for n in names]
                low = [max(0.0, h - lo) for h, (lo, _) in zip(heights, ci, strict=True)]
                high = [max(0.0, hi - h) for h, (_, hi) in zip(heights, ci, strict=True)]
                ax.errorbar(range(len(names)), heights, yerr=[low, high], fmt="none", c="k")
            ax.set_xticks(range(len(names)), [n.replace("constant_velocity", "cv") for n in names])
            ax.set_title(f"{title}: {label}", fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return True


def _rate(data: dict[str, Any], key: str) -> str:
    metrics = data["metrics"]
    low, high = metrics[key.replace("_rate", "_ci")]
    return f"{metrics[key]:.3f} [{low:.3f}, {high:.3f}]"


def _apart(a: dict[str, Any], b: dict[str, Any], key: str) -> bool:
    """True when the two cells' 95 % intervals of ``key`` do not overlap."""
    name = key.replace("_rate", "_ci")
    ci_a, ci_b = a["metrics"][name], b["metrics"][name]
    return bool(ci_a[1] < ci_b[0] or ci_b[1] < ci_a[0])


def _mean_interval(data: dict[str, Any], key: str) -> tuple[float, float, float]:
    """Mean of a per-episode value and its normal-approximation 95 % interval."""
    values = [float(e[key]) for e in data["per_episode"] if e.get(key) is not None]
    n = len(values)
    mean = sum(values) / max(n, 1)
    spread = math.sqrt(sum((v - mean) ** 2 for v in values) / max(n - 1, 1))
    half = 1.959963984540054 * spread / math.sqrt(max(n, 1))
    return mean, mean - half, mean + half


def _intrusion(data: dict[str, Any]) -> str:
    mean, low, high = _mean_interval(data, "intrusion_ratio")
    return f"{100 * mean:.1f} % [{100 * low:.1f}, {100 * high:.1f}]"


def _versus(ours: dict[str, Any], theirs: dict[str, Any]) -> str:
    """The collision and intrusion comparison of two cells, each with its verdict."""
    apart = _apart(ours, theirs, "success_rate") or _apart(ours, theirs, "collision_rate")
    a, b = _mean_interval(ours, "intrusion_ratio"), _mean_interval(theirs, "intrusion_ratio")
    intrusion_apart = a[2] < b[1] or b[2] < a[1]
    return (
        f"collision {_rate(ours, 'collision_rate')} vs {_rate(theirs, 'collision_rate')}: "
        + ("beyond the intervals" if apart else "within the intervals")
        + f"; intrusion {_intrusion(ours)} vs {_intrusion(theirs)}: "
        + ("beyond the intervals." if intrusion_apart else "within the intervals.")
    )


def findings() -> list[str]:
    """Comparisons computed from the stored cells (only those both of whose cells exist)."""
    lines = []
    column = "CrowdNav++"
    mpc, predictive = (
        load_cell(Cell(column, "mpc", "gnn")),
        load_cell(Cell(column, "predictive", "gnn")),
    )
    if mpc and predictive:
        verdict = (
            "beyond the intervals"
            if _apart(mpc, predictive, "success_rate")
            else ("within the intervals")
        )
        lines.append(
            f"- MPC vs predictive, gnn, 20 humans: success {_rate(mpc, 'success_rate')} "
            f"({mpc['episodes']} episodes) vs {_rate(predictive, 'success_rate')} "
            f"({predictive['episodes']}); collision {_rate(mpc, 'collision_rate')} vs "
            f"{_rate(predictive, 'collision_rate')}: the difference is {verdict}."
        )
    aware = load_cell(Cell(column, "mpc_intrusion", "gnn"))
    if mpc and aware:
        lines.append(
            f"- mpc_intrusion vs mpc, gnn, 20 humans: success {_rate(aware, 'success_rate')} vs "
            f"{_rate(mpc, 'success_rate')}, " + _versus(aware, mpc)
        )
    for planner in FORECAST_PLANNERS:
        base = load_cell(Cell(column, planner, "none"))
        if base is None:
            continue
        for forecaster in FORECASTERS[1:]:
            other = load_cell(Cell(column, planner, forecaster))
            if other is None:
                continue
            gain = other["metrics"]["success_rate"] - base["metrics"]["success_rate"]
            lines.append(
                f"- {planner}, 20 humans, {forecaster} vs none: success "
                f"{_rate(other, 'success_rate')} vs {_rate(base, 'success_rate')} "
                f"({gain:+.3f}), " + _versus(other, base)
            )
    return lines


def agent_findings(cells: Sequence[Cell]) -> list[str]:
    """Each trained agent against its base planner (residual agents) on the same test seeds."""
    from crowdnav_geo.policies.training import AGENTS_DIR

    lines = []
    for cell in cells:
        data = load_cell(cell) if cell.agent else None
        if data is None:
            continue
        card = json.loads((AGENTS_DIR / cell.policy / "card.json").read_text(encoding="utf-8"))
        action = card.get("config", {}).get("action", {})
        minutes = card.get("train_seconds", 0.0) / 60.0
        what = (
            f"{card['algorithm']}, {card.get('timesteps_done', card['total_timesteps']):,} steps "
            f"in {minutes:.0f} min"
        )
        if action.get("type") != "residual":
            lines.append(f"- {cell.label} ({what}): success {_rate(data, 'success_rate')}.")
            continue
        planner = action.get("base_planner", "mpc")
        base = load_cell(Cell(cell.column, planner, cell.forecaster))
        line = (
            f"- {cell.label} ({what}; a residual on {planner}, scale "
            f"{action.get('residual_scale', 0.5)}), {cell.column}: success "
            f"{_rate(data, 'success_rate')}, collision {_rate(data, 'collision_rate')} "
            f"({data['episodes']} episodes)"
        )
        if base is not None:
            apart = _apart(data, base, "success_rate") or _apart(data, base, "collision_rate")
            line += (
                f"; its base planner alone ({planner} + {cell.forecaster}): success "
                f"{_rate(base, 'success_rate')}, collision {_rate(base, 'collision_rate')} "
                f"({base['episodes']} episodes): "
                + ("beyond the intervals" if apart else "within the intervals")
            )
        lines.append(line + ".")
    return lines + agent_forecaster_findings(cells)


def _recipe(card: dict[str, Any]) -> str:
    """A card's training recipe with the forecaster left out (same recipe: comparable agents)."""
    config = json.loads(json.dumps(card.get("config", {})))
    config.get("forecast", {}).pop("name", None)
    keys = ("env_id", "algorithm", "algo_kwargs", "n_envs", "seed", "extractor")
    return json.dumps([config, [card.get(k) for k in keys]], sort_keys=True)


def agent_forecaster_findings(cells: Sequence[Cell]) -> list[str]:
    """Agents trained by the same recipe with a forecaster and with ``none``, compared."""
    from crowdnav_geo.policies.training import AGENTS_DIR

    by_recipe: dict[str, dict[str, tuple[Cell, dict[str, Any]]]] = {}
    for cell in cells:
        data = load_cell(cell) if cell.agent else None
        if data is None:
            continue
        card = json.loads((AGENTS_DIR / cell.policy / "card.json").read_text(encoding="utf-8"))
        by_recipe.setdefault(_recipe(card), {})[cell.forecaster] = (cell, data)
    lines = []
    for agents in by_recipe.values():
        if "none" not in agents:
            continue
        base_cell, base = agents["none"]
        for forecaster, (cell, data) in sorted(agents.items()):
            if forecaster == "none":
                continue
            lines.append(
                f"- Trained agents, {cell.column}, same recipe, {forecaster} ({cell.policy}) vs "
                f"none ({base_cell.policy}): success {_rate(data, 'success_rate')} vs "
                f"{_rate(base, 'success_rate')} ({data['episodes']} and {base['episodes']} "
                "episodes), " + _versus(data, base) + " " + _paired(data, base)
            )
    return lines


def _paired(ours: dict[str, Any], theirs: dict[str, Any]) -> str:
    """Exact two-sided McNemar test of success on the test episodes both cells ran.

    Both cells run the test seeds in order from ``FIRST_SEED``, so episode ``i`` of one and of the
    other start from the same scene; only the episodes that one solved and the other did not
    (the discordant pairs) carry information about the difference.
    """
    count, only_ours, only_theirs, p_value = paired_outcomes(
        ours["per_episode"], theirs["per_episode"]
    )
    return (
        f"Paired over the same {count} test episodes: {only_ours} solved only with the "
        f"forecaster, {only_theirs} only without (exact McNemar p = {p_value:.3g})."
    )


def write_report(cells: Sequence[Cell]) -> Path:
    """Regenerate ``docs/results/navigation.md`` (and the plot) from the stored cells."""
    from crowdnav_geo import registration

    lines = [
        "# Navigation on the anchors' protocols",
        "",
        "Regenerate (resumes; cells already at the requested episode count are skipped): "
        "`python -m crowdnav_geo.policies.study --episodes 500`. One JSON per cell in "
        "`docs/results/navigation/`. Every cell runs the same test seeds, 10000 onwards; rates "
        "carry 95 % Wilson intervals; nav. time and path length are over successful episodes; "
        "discomfort is the share of steps closer than 0.2 m to a human; intrusion is CrowdNav++'s "
        "test metric, the share of steps at which the robot stands where a human actually is "
        "within the next 1.25 s (true future, so it is comparable across forecasters); ADE/FDE "
        "score the forecasts online (``none``: n/a). "
        "Planners that ignore forecasts (orca, social_force, goal) run once, with ``none``.",
        "",
        "How to read the forecaster rows: with ``none`` the predictive and MPC planners still "
        "extrapolate every shown human at its *current* velocity (read every 0.25 s step), so "
        "``none`` means no learned or look-ahead forecast, not no motion model. A forecast is made "
        "at each 0.4 s history frame and held until the next, so at the protocols' 0.25 s step it "
        "is up to 0.4 s old when read: the MPC re-anchors it to each human's current position and "
        "blends it with the current velocity, whose weight falls linearly from 1 now to 0 at "
        "3.2 s (``velocity_blend``, chosen on validation seeds 30000-30199); the predictive "
        "planner does neither. ``mpc_intrusion`` is the MPC with one more cost term: it keeps "
        "off where the forecast puts a human within the next 1.25 s (weight and margin chosen on "
        "the same validation seeds, `mpc_intrusion.md`). Cells with fewer than 200 episodes are "
        "partial runs.",
        "",
        "Trained agents (rows named after their folder under ``agents/``) are SB3 PPO policies. "
        "A *residual* agent acts through ``config.action.type = 'residual'``: its action is a "
        "correction added to its base planner's (``base + 0.5 * action``, in units of the "
        "preferred speed), and it sees the planner's action in its observation; so it starts "
        "as good as the planner and PPO learns what to change. Its card holds the training "
        "command, time and steps.",
        "",
    ]
    for column, env_id in COLUMNS.items():
        lines += [f"## {column} (`{env_id}`)", ""]
        lines += column_table(column, cells)
        lines.append("")
        anchors = [a for a in ANCHORS if a[0] == column]
        if anchors:
            lines += ["Published by the anchor (its own simulator):", ""]
            lines += [f"- {name}: {figures} ({source})" for _, name, figures, source in anchors]
            lines.append("")
    found = [*agent_findings(cells), *findings()]
    if not any(cell.agent for cell in cells):
        found.append(
            "- No trained agent (PPO/SAC) has a card on a study column yet, so there are no agent "
            "rows; `crowdgeo policy train --env <id>` writes one that the next run picks up."
        )
    lines += ["## Findings", "", *found, ""]
    doc = registration.__doc__ or ""
    differences = doc[doc.index("Both keep the forecaster frame") :].strip()
    lines += ["## Protocols and the differences that remain", "", differences, ""]
    if forecaster_plot(cells, RESULTS / "navigation.png"):
        lines += ["## What each forecaster buys", "", "![forecasters](navigation.png)", ""]
    path = RESULTS / "navigation.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Run the unfinished cells, then write the report."""
    import crowdnav_geo  # noqa: F401

    parser = argparse.ArgumentParser(description="Run the navigation study (resumable).")
    parser.add_argument("--episodes", type=int, default=500, help="episodes per planner cell")
    parser.add_argument(
        "--agent-episodes", type=int, default=500, help="episodes per trained-agent cell"
    )
    parser.add_argument("--chunk", type=int, default=25, help="episodes between saves")
    parser.add_argument("--only", nargs="*", default=None, help="cell keys (prefix match)")
    parser.add_argument("--report-only", action="store_true", help="only rewrite the report")
    args = parser.parse_args(argv)
    cells = all_cells()
    if not args.report_only:
        for cell in selected_cells(cells, args.only):
            episodes = args.agent_episodes if cell.agent else args.episodes
            stored = load_cell(cell)
            if stored is not None and stored["episodes"] >= episodes:
                continue
            run_cell(cell, episodes, args.chunk)
            write_report(cells)
    print(f"wrote {write_report(cells)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
