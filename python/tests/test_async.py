"""The asynchronous mode (EnvPool's ``async_reset`` / ``send`` / ``recv``): each env's
results are its ``step`` results for the same actions, the order repeats, misuse is
refused."""

from __future__ import annotations

import numpy as np
import pytest

import wholearm

from conftest import SMALL_BOX

N = 8
DECISIONS = 40


def _streams(batch_size: int | None) -> tuple[list[list[tuple]], list[int]]:
    """Per env, (obs, reward, ended) at each of its decisions under its own action
    sequence; through ``step`` (``batch_size`` None) or ``send``/``recv``."""
    rngs = [np.random.default_rng(100 + i) for i in range(N)]
    streams: list[list[tuple]] = [[] for _ in range(N)]
    order: list[int] = []
    if batch_size is None:
        env = wholearm.VectorEnv(SMALL_BOX, num_envs=N, seed=4)
        obs, _ = env.reset()
        for i in range(N):
            streams[i].append((obs[i].tobytes(), 0.0, False))
        for _ in range(DECISIONS):
            acts = np.array([r.integers(0, 27) for r in rngs])
            obs, rew, term, trunc, _ = env.step(acts)
            for i in range(N):
                streams[i].append((obs[i].tobytes(), float(rew[i]), bool(term[i] or trunc[i])))
        return streams, order
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=N, seed=4, batch_size=batch_size)
    env.async_reset()
    left = np.full(N, DECISIONS + 1)
    while left.any():
        obs, rew, term, trunc, info = env.recv()
        ids = info["env_id"]
        assert ids.dtype == np.int64 and 0 < len(ids) <= batch_size
        assert obs.shape == (len(ids), 6) and rew.shape == (len(ids),)
        for j, i in enumerate(ids):
            streams[i].append((obs[j].tobytes(), float(rew[j]), bool(term[j] or trunc[j])))
        order.extend(ids.tolist())
        left[ids] -= 1
        again = ids[left[ids] > 0]
        env.send(np.array([rngs[i].integers(0, 27) for i in again], dtype=np.int64), again)
    return streams, order


def test_each_env_gets_its_step_results_and_the_order_repeats():
    sync, _ = _streams(None)
    a, order_a = _streams(3)
    b, order_b = _streams(3)
    assert a == b and order_a == order_b
    assert a == sync
    assert order_a[:N] != list(range(N)) or order_a[N : 2 * N] != list(range(N))


def test_send_and_recv_refuse_misuse():
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=4, batch_size=2)
    env.async_reset()
    *_, info = env.recv()
    np.testing.assert_array_equal(info["env_id"], [0, 1])
    with pytest.raises(ValueError, match="result waiting"):
        env.send(np.array([0]), np.array([2]))
    with pytest.raises(ValueError, match="out of range"):
        env.send(np.array([0]), np.array([9]))
    with pytest.raises(ValueError, match=r"actions\[0\] = 27"):
        env.send(np.array([27]), np.array([0]))
    with pytest.raises(TypeError, match="integer"):
        env.send(np.array([0]), np.array([0.5]))
    env.send(np.array([0, 13]), np.array([0, 1]))
    with pytest.raises(ValueError, match="in flight"):
        env.send(np.array([0]), np.array([0]))
    with pytest.raises(ValueError, match="batch_size"):
        wholearm.VectorEnv(SMALL_BOX, num_envs=4, batch_size=5)
