"""Windows from the simulator's own crowds."""

import numpy as np
import pytest

from crowdnav_geo.data.simulated import SIM_SEED_BASE, SimSource, simulated_windows
from crowdnav_geo.errors import ConfigError

SOURCE = "sim:circle_crossing+corridor:social_force:1000000-1000004"


def test_parse_round_trips_and_splits_disjoint_parts() -> None:
    source = SimSource.parse(SOURCE)
    assert str(source) == SOURCE
    assert source.scenarios == ("circle_crossing", "corridor")
    train, val = source.seeds("train"), source.seeds("val")
    assert train == [1000000, 1000001, 1000002, 1000003] and val == [1000004]
    assert not set(train) & set(val)


@pytest.mark.parametrize(
    "text",
    [
        "sim:circle_crossing:social_force",
        "eth:a:b:1-2",
        "sim::social_force:1-2",
        "sim:c:s:5-1",
        "sim:c:s:a-b",
    ],
)
def test_bad_sources_are_named(text: str) -> None:
    with pytest.raises(ConfigError, match="simulated source"):
        SimSource.parse(text)


def test_windows_are_reproducible_and_walk() -> None:
    first = simulated_windows("sim:circle_crossing:social_force:1000000-1000001", "train")
    again = simulated_windows("sim:circle_crossing:social_force:1000000-1000001", "train")
    np.testing.assert_array_equal(first.positions, again.positions)
    assert len(first) > 0 and first.obs_len == 8 and first.seq_len == 20
    steps = np.linalg.norm(first.pred_displacements, axis=-1)[
        np.broadcast_to(first.mask[:, None], first.pred_displacements.shape[:3])
    ]
    assert 0.1 < float(np.median(steps)) < 0.8  # m per 0.4 s: walking pace


def test_shipped_training_seeds_are_disjoint_from_evaluation_seeds() -> None:
    from crowdnav_geo.forecast.gnn_forecaster import (
        LOOP_WEIGHT_SETS,
        loop_weights_path,
        weights_card,
    )

    for name in ("social_force", "orca"):
        assert name in LOOP_WEIGHT_SETS
        card = weights_card(loop_weights_path(name))
        assert card is not None, f"the {name} weights ship without a card"
        source = SimSource.parse(card["source"])
        assert source.first_seed >= SIM_SEED_BASE
        assert card["behavior"] == name
