from pathlib import Path

import numpy as np
import pytest

from crowdnav_geo.data import (
    RECORDINGS,
    build_windows,
    default_data_root,
    load_windows,
    read_trajectories,
    recording_path,
)
from crowdnav_geo.data.stats import split_stats
from crowdnav_geo.errors import ConfigError, DatasetNotFoundError


def test_all_fifteen_counts_match_the_paper(data_root: Path, paper_counts: dict) -> None:
    stats = split_stats(data_root)
    measured = {
        scene: {
            part: (s["windows"], s["pedestrians"], s["max_pedestrians"])
            for part, s in parts.items()
        }
        for scene, parts in stats.items()
    }
    assert measured == paper_counts


def _loop_windows(path: Path) -> list[tuple[list[int], dict[int, np.ndarray]]]:
    """Windows by the definition, one window and one pedestrian at a time."""
    rows = np.loadtxt(path)
    frames = sorted(set(rows[:, 0].astype(int)))
    out = []
    for start in range(len(frames) - 19):
        chosen = frames[start : start + 20]
        tracks = {}
        for ped in sorted(set(rows[np.isin(rows[:, 0].astype(int), chosen), 1].astype(int))):
            mine = rows[rows[:, 1].astype(int) == ped]
            by_frame = {int(f): xy for f, *xy in mine[:, [0, 2, 3]]}
            if all(f in by_frame for f in chosen):
                tracks[ped] = np.array([by_frame[f] for f in chosen])
        if len(tracks) >= 2:
            out.append((chosen, tracks))
    return out


def test_vectorised_windows_equal_a_plain_loop(data_root: Path) -> None:
    path = recording_path("biwi_hotel", "val", data_root)
    expected = _loop_windows(path)
    ws = build_windows(read_trajectories(path))
    assert len(ws) == len(expected)
    for w, (frames, tracks) in enumerate(expected):
        np.testing.assert_array_equal(ws.frame_ids[w], frames)
        ids = sorted(tracks)
        assert ws.ped_ids[w, : len(ids)].tolist() == ids
        assert ws.mask[w].sum() == len(ids)
        for slot, ped in enumerate(ids):
            np.testing.assert_allclose(ws.positions[w, :, slot], tracks[ped], atol=1e-5)
            moves = np.diff(tracks[ped], axis=0)
            np.testing.assert_allclose(ws.displacements[w, 1:, slot], moves, atol=1e-5)
            np.testing.assert_array_equal(ws.displacements[w, 0, slot], [0.0, 0.0])
    assert (ws.positions.transpose(0, 2, 1, 3)[~ws.mask] == 0).all()


def test_frame_id_gaps_do_not_break_windows(tmp_path: Path) -> None:
    # Frames 0..190 step 10, except that 100 is missing: 20 distinct ids still form one window.
    frames = [f for f in range(0, 210, 10) if f != 100]
    lines = [f"{f}\t{p}\t{f / 10 + p}\t{p}" for f in frames for p in (1, 2)]
    path = tmp_path / "gap.txt"
    path.write_text("\n".join(lines))
    ws = build_windows(read_trajectories(path))
    assert len(ws) == 1
    assert 100 not in ws.frame_ids[0]


def test_window_views_and_subset(data_root: Path) -> None:
    ws = load_windows("eth", "test", data_root)
    assert ws.obs_positions.shape == (70, 8, 5, 2)
    assert ws.pred_displacements.shape == (70, 12, 5, 2)
    np.testing.assert_allclose(
        ws.pred_positions[:, -1],
        ws.obs_positions[:, -1] + ws.pred_displacements.sum(axis=1),
        atol=1e-4,
    )
    small = ws.subset(np.flatnonzero(ws.num_peds == 2))
    assert small.max_peds == 2 and (small.num_peds == 2).all()


def test_recordings_in_sorted_order() -> None:
    assert list(RECORDINGS) == sorted(RECORDINGS)


def test_root_precedence(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("CROWDGEO_DATA", str(tmp_path / "env"))
    assert default_data_root(tmp_path / "arg") == tmp_path / "arg"
    assert default_data_root() == tmp_path / "env"
    monkeypatch.delenv("CROWDGEO_DATA")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert default_data_root() == tmp_path / "cache" / "crowdnav-geo" / "eth_ucy"


def test_missing_dataset_says_how_to_fetch(tmp_path: Path) -> None:
    with pytest.raises(DatasetNotFoundError, match="crowdgeo data fetch"):
        load_windows("eth", "test", root=tmp_path)


def test_unknown_scene_and_part() -> None:
    with pytest.raises(ConfigError, match="unknown scene 'mall'"):
        load_windows("mall", "test")
    with pytest.raises(ConfigError, match="unknown split part"):
        load_windows("eth", "dev")  # type: ignore[arg-type]
