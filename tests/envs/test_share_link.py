"""The parent's links to its shares: the in-process share, polling receives, bad settings."""

from __future__ import annotations

import math
import multiprocessing as mp

import numpy as np
import pytest

from crowdnav_geo.envs.action import InvalidActionError
from crowdnav_geo.envs.share_link import InProcessShare, check_spin, receive
from crowdnav_geo.envs.vector_env import BatchedForecastVectorEnv, checked_actions

CONFIG = {"num_humans": 3, "time_limit": 3.0, "forecast": {"name": "constant_velocity"}}


def test_in_process_share_answers_in_the_order_sent_and_reports_failures():
    def answer(command, payload):
        if command == "fail":
            raise KeyError(payload)
        return command, payload

    closed = []
    share = InProcessShare(answer, lambda: closed.append(True))
    assert not share.poll()
    share.send(("a", 1))
    share.send(("fail", "x"))
    share.send(("b", 2))
    assert share.poll()
    assert share.recv() == ("ok", ("a", 1))
    status, error = share.recv()
    assert status == "error" and isinstance(error, KeyError)
    assert share.recv() == ("ok", ("b", 2))
    with pytest.raises(EOFError, match="no command"):
        share.recv()
    share.close()
    share.close()
    assert closed == [True]


@pytest.mark.parametrize("spin_s", [0.0, 0.05])
def test_receive_polls_then_takes_the_message(spin_s):
    parent, child = mp.Pipe()
    child.send({"x": np.arange(3)})
    message = receive(parent, spin_s)
    np.testing.assert_array_equal(message["x"], np.arange(3))
    assert not parent.poll()
    child.close()
    with pytest.raises(EOFError):
        receive(parent, spin_s)  # the other end is gone: no endless polling
    parent.close()


def test_spin_setting_defaults_and_rejects_nonsense():
    assert check_spin(None, 1) > 0.0  # one process always has a core
    assert check_spin(None, 10_000) == 0.0  # more processes than cores: block at once
    assert check_spin(0.0, 2) == 0.0
    for bad in (-0.1, math.inf, math.nan):
        with pytest.raises(ValueError, match="spin_s"):
            check_spin(bad, 2)


def test_a_bad_action_batch_moves_no_sub_env():
    envs = BatchedForecastVectorEnv(2, config=CONFIG)
    envs.reset(seed=0)
    before = [env.sim.time for env in envs.envs]
    bad = np.zeros((2, 2), np.float32)
    bad[1, 0] = np.nan
    with pytest.raises(InvalidActionError, match="sub-env 1 must be finite"):
        envs.step(bad)
    with pytest.raises(InvalidActionError, match="one row per sub-env"):
        envs.step(np.zeros((3, 2), np.float32))
    assert [env.sim.time for env in envs.envs] == before
    envs.step(np.zeros((2, 2), np.float32))
    assert all(env.sim.time > t for env, t in zip(envs.envs, before, strict=True))
    envs.close()


def test_non_numeric_actions_pass_the_batch_check_unchanged():
    actions = [{"v": 1}, {"v": 2}]
    assert checked_actions(actions, 2) is actions


def test_serve_runs_the_idle_work_after_each_reply():
    """A worker replies first, then does its early work, in that order, every command."""
    import threading

    from crowdnav_geo.envs.share_link import serve

    events: list[str] = []

    class Share:
        def close(self) -> None:
            events.append("closed")

    parent, child = mp.Pipe()

    def answer(share: Share, command: str, payload: int) -> int:
        events.append(f"answer {payload}")
        return payload * 2

    worker = threading.Thread(
        target=serve,
        args=(child, Share, answer, 0.0),
        kwargs={"idle": lambda s: events.append("idle")},
    )
    worker.start()
    assert parent.recv() == ("ok", None)  # built
    for k in (1, 2):
        parent.send(("step", k))
        assert parent.recv() == ("ok", 2 * k)
    parent.send(("close", None))
    assert parent.recv() == ("ok", None)
    worker.join(timeout=5)
    assert events == ["answer 1", "idle", "answer 2", "idle", "closed"]
