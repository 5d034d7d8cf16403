"""The Gymnasium environments: spaces, dtypes, shapes, autoreset, time-outs, errors."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import wholearm

from conftest import LARGE_BOX, SMALL_BOX

# Action digits per joint: 0 = +Δ, 1 = hold, 2 = −Δ; shoulder most significant.
HOLD = 1 * 9 + 1 * 3 + 1


def test_spaces_and_dtypes():
    sc = wholearm.load_scenario(SMALL_BOX)
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=4)
    d = 3 + 3  # three joint angles, x, y, θ
    assert env.num_envs == 4
    obs_space = env.single_observation_space
    assert isinstance(obs_space, spaces.Box)
    assert obs_space.shape == (d,) and obs_space.dtype == np.float32
    limits = [link["limits"] for link in sc["robot"]["links"]]
    expected_low = [lo for lo, _ in limits] + [sc["features"]["x"][0], sc["features"]["y"][0], 0.0]
    expected_high = [hi for _, hi in limits] + [
        sc["features"]["x"][1],
        sc["features"]["y"][1],
        sc["features"]["theta_period"],
    ]
    np.testing.assert_array_equal(obs_space.low, np.float32(expected_low))
    np.testing.assert_array_equal(obs_space.high, np.float32(expected_high))
    assert env.single_action_space == spaces.Discrete(27)
    assert isinstance(env.observation_space, spaces.Box)
    assert env.observation_space.shape == (4, d)
    assert env.action_space == spaces.MultiDiscrete([27] * 4)
    assert env.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP

    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (4, d) and info == {}
    assert env.observation_space.contains(obs)
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    assert obs.dtype == np.float32
    assert rew.dtype == np.float32 and rew.shape == (4,)
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_
    assert info["outcome"].dtype == np.int8
    assert info["contacts"].dtype == np.uint16
    assert info["closure"].dtype == np.bool_
    for k in ("outcome", "contacts", "closure"):
        assert info[f"_{k}"].dtype == np.bool_ and info[f"_{k}"].shape == (4,)
    env.close()
    assert env.closed


def test_time_left_feature_widens_the_observation():
    sc = wholearm.load_scenario(SMALL_BOX)
    sc["features"]["time_left"] = True
    env = wholearm.VectorEnv(sc, num_envs=2)
    assert env.single_observation_space.shape == (7,)
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs[:, -1], 1.0)
    obs, *_ = env.step(np.zeros(2, dtype=np.int64))
    np.testing.assert_allclose(obs[:, -1], 1 - 1 / 35, rtol=1e-6)


@pytest.mark.parametrize("n", [1, 256])
def test_reset_and_step_shapes(n):
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=n)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (n, 6)
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs, rew, term, trunc, info = env.step(rng.integers(0, 27, size=n))
        assert obs.shape == (n, 6)
        for a in (rew, term, trunc, info["outcome"], info["contacts"], info["closure"]):
            assert a.shape == (n,)
        assert np.isfinite(obs).all()
    # The start states are the test points, row by row.
    grid = wholearm.load_scenario(SMALL_BOX)["test_region"]
    first, _ = env.reset(seed=3)
    assert first[0, 3] == pytest.approx(grid["center"][0] - grid["size"] / 2)
    assert first[0, 4] == pytest.approx(grid["center"][1] - grid["size"] / 2)
    np.testing.assert_array_equal(first[:, :3], 0.0)


def test_copy_false_returns_the_buffers():
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=3, copy=False)
    a, _ = env.reset()
    b, *_ = env.step(np.zeros(3, dtype=np.int64))
    assert a is b  # one buffer, overwritten
    env2 = wholearm.VectorEnv(SMALL_BOX, num_envs=3)
    c, _ = env2.reset()
    d, *_ = env2.step(np.zeros(3, dtype=np.int64))
    assert c is not d and not np.array_equal(c, d)


def run_until_an_episode_ends(env, action, limit=100):
    n = env.num_envs
    acts = np.full(n, action, dtype=np.int64)
    for t in range(limit):
        obs, rew, term, trunc, info = env.step(acts)
        ended = term | trunc
        if ended.any():
            return t, obs, rew, term, trunc, info
    raise AssertionError("no episode ended")


def test_next_step_autoreset():
    sc = wholearm.load_scenario(SMALL_BOX)
    points = np.array(
        [
            [sc["test_region"]["center"][0] + dx, sc["test_region"]["center"][1] + dy]
            for dy in np.linspace(-0.127, 0.127, 10)
            for dx in np.linspace(-0.127, 0.127, 10)
        ],
        dtype=np.float32,
    )
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=8)
    env.reset(seed=0)
    _, obs, rew, term, trunc, info = run_until_an_episode_ends(env, 0)
    ended = term | trunc
    i = int(np.flatnonzero(ended)[0])
    assert info["outcome"][i] >= 0 and info["_outcome"][i]
    assert (info["outcome"][~ended] == -1).all()
    final = obs[i].copy()
    assert not np.allclose(final[:3], 0.0)  # the arm moved during the episode
    # Next step: the ended env's action is ignored and it starts its next episode
    # (env i's second start is test point i + 1), reward 0, flags clear.
    obs2, rew2, term2, trunc2, info2 = env.step(np.full(8, 26, dtype=np.int64))
    assert rew2[i] == 0.0 and not term2[i] and not trunc2[i]
    assert info2["outcome"][i] == -1
    np.testing.assert_array_equal(obs2[i, :3], 0.0)
    np.testing.assert_allclose(obs2[i, 3:5], points[i + 1], atol=1e-6)
    # The reset ignores the action: any action at that step gives the same result.
    env_b = wholearm.VectorEnv(SMALL_BOX, num_envs=8)
    env_b.reset(seed=0)
    run_until_an_episode_ends(env_b, 0)
    acts = np.full(8, 26, dtype=np.int64)
    acts[i] = 13
    obs_b, rew_b, *_ = env_b.step(acts)
    np.testing.assert_array_equal(obs_b[i], obs2[i])
    assert rew_b[i] == rew2[i]


def test_gymnasium_episode_statistics_wrapper():
    env = gym.wrappers.vector.RecordEpisodeStatistics(wholearm.VectorEnv(SMALL_BOX, num_envs=4))
    env.reset(seed=0)
    totals = np.zeros(4)
    seen = 0
    for _ in range(60):
        obs, rew, term, trunc, info = env.step(np.zeros(4, dtype=np.int64))
        totals += rew
        if "episode" in info:
            for i in np.flatnonzero(info["_episode"]):
                assert info["episode"]["r"][i] == pytest.approx(totals[i], rel=1e-5)
                totals[i] = 0.0
                seen += 1
    assert seen > 0


def short_episode_scenario(timeout):
    sc = wholearm.load_scenario(SMALL_BOX)
    sc["control"]["action_cap"] = 3
    sc["control"]["timeout"] = timeout
    return sc


@pytest.mark.parametrize("timeout", ["Failure", "Truncate"])
def test_terminated_or_truncated_follows_the_scenario(timeout):
    sc = short_episode_scenario(timeout)
    env = wholearm.VectorEnv(sc, num_envs=2)
    assert env.timeout == timeout.lower()
    env.reset(seed=0)
    hold = np.full(2, HOLD, dtype=np.int64)  # the arm never moves: a time-out
    for _ in range(2):
        _, rew, term, trunc, _ = env.step(hold)
        assert not term.any() and not trunc.any()
        np.testing.assert_array_equal(rew, sc["rewards"]["no_contact"])
    _, rew, term, trunc, info = env.step(hold)
    assert (info["outcome"] == wholearm.OUTCOMES.index("timeout")).all()
    if timeout == "Failure":
        assert term.all() and not trunc.any()
        np.testing.assert_array_equal(rew, sc["rewards"]["timeout"])
    else:
        assert trunc.all() and not term.any()
        np.testing.assert_array_equal(rew, sc["rewards"]["no_contact"])


def test_timeout_argument_overrides_the_file():
    # single_arm_small_box.ron says `timeout: Truncate`.
    assert wholearm.load_scenario(SMALL_BOX)["control"]["timeout"] == "Truncate"
    assert wholearm.VectorEnv(SMALL_BOX).timeout == "truncate"
    sc = short_episode_scenario("Truncate")
    env = wholearm.VectorEnv(sc, num_envs=1, timeout="failure")
    env.reset()
    for _ in range(3):
        _, _, term, trunc, _ = env.step([HOLD])
    assert term[0] and not trunc[0]
    with pytest.raises(ValueError, match="timeout"):
        wholearm.VectorEnv(SMALL_BOX, timeout="sometimes")


def test_single_env_passes_check_env():
    env = gym.make("wholearm/Grasp-v0", scenario=str(SMALL_BOX), render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(wholearm.make(LARGE_BOX), skip_render_check=True)
    assert [str(w.message) for w in caught] == []


def test_single_env_episode():
    env = wholearm.make(short_episode_scenario("Failure"))
    obs, info = env.reset(seed=1)
    assert obs.shape == (6,) and info == {}
    for t in range(3):
        obs, rew, term, trunc, info = env.step(HOLD)
        assert isinstance(rew, float) and isinstance(term, bool)
        assert set(info) == {"outcome", "contacts", "closure"}
    assert term and info["outcome"] == "timeout" and rew == -100.0
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs[:3], 0.0)
    with pytest.raises(ValueError, match="0..27"):
        env.step(27)
    with pytest.raises(TypeError):
        env.step(1.5)
    obs, *_ = env.step(np.int64(0))  # still usable after the errors
    assert obs.shape == (6,)


def test_registration_make_and_make_vec():
    env = gym.make("wholearm/Grasp-v0", scenario=str(SMALL_BOX))
    assert isinstance(env.unwrapped, wholearm.GraspEnv)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    venv = gym.make_vec("wholearm/Grasp-v0", num_envs=8, scenario=str(SMALL_BOX))
    assert isinstance(venv, wholearm.VectorEnv) and venv.num_envs == 8
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (8, 6)
    venv.step(venv.action_space.sample())


@pytest.mark.parametrize(
    "actions, error, message",
    [
        (np.zeros(3, dtype=np.int64), ValueError, r"shape \(4,\)"),
        (np.zeros((4, 1), dtype=np.int64), ValueError, r"shape \(4,\)"),
        (np.zeros(4, dtype=np.float32), TypeError, "integer"),
        (np.array([0, 1, 27, 3]), ValueError, r"actions\[2\] = 27"),
        (np.array([0, -1, 2, 3]), ValueError, r"actions\[1\] = -1"),
        ([True, False, True, False], TypeError, "integer"),
    ],
)
def test_wrong_actions_raise(actions, error, message):
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=4)
    ref = wholearm.VectorEnv(SMALL_BOX, num_envs=4)
    env.reset(seed=0)
    ref.reset(seed=0)
    with pytest.raises(error, match=message):
        env.step(actions)
    # Nothing was stepped: the env goes on exactly like one that saw no bad call.
    ok = np.arange(4)
    np.testing.assert_array_equal(env.step(ok)[0], ref.step(ok)[0])


def test_reset_with_options_and_bad_constructor_arguments():
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=2)
    env.reset(options={})
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"start": 3})
    with pytest.raises(ValueError, match="num_envs"):
        wholearm.VectorEnv(SMALL_BOX, num_envs=0)
    with pytest.raises(ValueError, match="envs_per_world"):
        wholearm.VectorEnv(SMALL_BOX, num_envs=2, envs_per_world=0)
    with pytest.raises(OverflowError):
        wholearm.VectorEnv(SMALL_BOX, num_envs=-1)
    with pytest.raises(TypeError, match="scenario"):
        wholearm.VectorEnv(42)


def _object_centroid(img: np.ndarray) -> np.ndarray:
    """Mean pixel position of the object's fill (grey, or green in force closure)."""
    grey = np.all(img == np.array([150, 160, 172], dtype=np.uint8), axis=-1)
    ys, xs = np.nonzero(grey)
    assert xs.size > 50, "the object is drawn"
    return np.array([xs.mean(), ys.mean()])


def test_render_rgb_array_shows_the_object_where_it_is():
    env = wholearm.make(LARGE_BOX, render_mode="rgb_array")
    assert "rgb_array" in env.metadata["render_modes"]
    obs, _ = env.reset(seed=0)
    first = env.render()
    assert first.shape == (400, 400, 3) and first.dtype == np.uint8
    start = _object_centroid(first)
    # The base action until the object has moved 3 cm; its pixels move with it.
    for _ in range(40):
        new, _, term, trunc, _ = env.step(0)
        if term or trunc or np.hypot(*(new[6:8] - obs[6:8])) > 0.03:
            break
    moved = np.hypot(*(new[6:8] - obs[6:8]))
    assert moved > 0.03, "the base policy pushes the object"
    img = env.render()
    shift = np.hypot(*(_object_centroid(img) - start))
    assert shift > 3.0, f"the object moved {moved:.3f} m but its pixels {shift:.1f} px"
    assert not np.array_equal(img, first)
    # Without a render mode nothing is drawn; an unknown mode is refused.
    assert wholearm.make(LARGE_BOX).render() is None
    with pytest.raises(ValueError, match="render_mode"):
        wholearm.make(LARGE_BOX, render_mode="human")


def test_vector_env_renders_every_env():
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=3, render_mode="rgb_array")
    env.reset(seed=0)
    frames = env.render()
    assert len(frames) == 3 and all(f.shape == (400, 400, 3) for f in frames)
    assert not np.array_equal(frames[0], frames[1]), "envs start at different test points"
    small = env.render_env(2, width=64, height=32)
    assert small.shape == (32, 64, 3)
    with pytest.raises(ValueError, match="env 3"):
        env.render_env(3)


def test_noise_perturbs_what_the_policy_sees_and_repeats_exactly():
    plain = wholearm.VectorEnv(SMALL_BOX, num_envs=4)
    noisy = wholearm.VectorEnv(SMALL_BOX, num_envs=4, noise={"observation": [0.01]})
    again = wholearm.VectorEnv(SMALL_BOX, num_envs=4, noise={"observation": [0.01]})
    a, _ = plain.reset(seed=0)
    b, _ = noisy.reset(seed=0)
    c, _ = again.reset(seed=0)
    assert not np.array_equal(a, b) and np.abs(a - b).max() < 0.05
    np.testing.assert_array_equal(b, c)
    moderate = SMALL_BOX.parent / "noise" / "moderate.ron"
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=2, noise=str(moderate))
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.int64))
    off = wholearm.VectorEnv(SMALL_BOX, num_envs=2, noise="off")
    np.testing.assert_array_equal(off.reset(seed=0)[0], a[:2])
    with pytest.raises(ValueError, match="noise"):
        wholearm.VectorEnv(SMALL_BOX, num_envs=1, noise={"actuator": -1.0})
    with pytest.raises(ValueError, match="nope"):
        wholearm.VectorEnv(SMALL_BOX, num_envs=1, noise="nope.ron")
