"""Sullivan et al.'s cliff scan on Gymnasium environments (issue 33, part 1).

- On a planted profile: an environment whose one-step episode pays, for the action the policy
  takes at scan point (k, j), a return p[k][j] chosen here by hand, so the scan's returns are p
  exactly and its cliffs must be where the documented rule puts them — worked out by hand below,
  not by the code under test.
- Against SB3 itself: every point's mean return is SB3's `predict(deterministic=True)` with the
  point's weights loaded, flown on the same seeded Pendulum-v1 episodes, to 1e-6 relative.
"""

import json

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import TD3

import rlscape
from rlscape import _rlscape
from rlscape.sb3 import RlscapeCallback
from test_gym_surface import load_actor, sb3_return

OBS = np.array([0.3, -0.2, 0.5], dtype=np.float32)

# rows are snapshots, columns step sizes; the scan's range is [0, 10], so a cliff is a drop to
# at most half the previous return (above 0) by more than 2.5
PLANTED = [
    [10, 10, 4, 5, 5],   # 10 → 4: halves and drops 6: a cliff at j = 2
    [8, 8, 5, 5, 5],     # 8 → 5: drops 3 > 2.5 but keeps more than half: none
    [6, 6, 6, 2, 2],     # 6 → 2: both: a cliff at j = 3
    [2, 0.9, 0, 0, 0],   # 2 → 0.9 and 0.9 → 0 halve, but drop 1.1 and 0.9 < 2.5: none
]
CLIFFS = [(0, 2), (2, 3)]


class Planted(gym.Env):
    """One step from a fixed observation; the reward is the planted return of the scan point
    whose action is nearest the one taken."""

    def __init__(self, actions, returns):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
        self.action_space = gym.spaces.Box(-2.0, 2.0, (1,), np.float32)
        self.actions, self.returns = actions, returns

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return OBS.copy(), {}

    def step(self, a):
        k = int(np.argmin(np.abs(self.actions - float(np.asarray(a)[0]))))
        return OBS.copy(), float(self.returns[k]), False, True, {}


@pytest.fixture(scope="module")
def td3(tmp_path_factory):
    d = tmp_path_factory.mktemp("td3")
    model = TD3("MlpPolicy", "Pendulum-v1", seed=0, device="cpu", learning_starts=50,
                policy_kwargs=dict(net_arch=[16, 16]))
    model.learn(400, callback=RlscapeCallback(d / "run", snapshot_every=100))
    return model, d / "run"


def test_cliffs_follow_the_rule_on_a_planted_profile(td3, tmp_path):
    model, run = td3
    steps = len(PLANTED[0])
    plan = _rlscape.scan_points(str(run), steps, 0.5, "final")
    points = plan["points"]
    rows = len(points) // steps
    assert rows >= len(PLANTED), "the run has fewer snapshots than the profile's rows"
    # SB3's own action at every scan point, and the return planted for it
    acts = []
    for w in points:
        load_actor(model, w)
        acts.append(float(model.predict(OBS, deterministic=True)[0][0]))
    acts = np.array(acts)
    gaps = np.abs(acts[:, None] - acts[None, :]) + np.eye(len(acts))
    assert gaps.min() > 1e-4, "two scan points act alike: the planted returns cannot tell them apart"
    planted = np.full((rows, steps), 5.0)
    planted[:len(PLANTED)] = PLANTED
    s = rlscape.scan(run, env=lambda: Planted(acts, planted.ravel()), grid=steps, max_step=0.5, episodes=2,
                     n_envs=3, seed=1, out=tmp_path / "scan")
    np.testing.assert_array_equal(s.mean_return, planted)
    assert s.cliffs == CLIFFS
    j = json.loads((tmp_path / "scan" / "scan.json").read_text())
    assert [tuple(c) for c in j["cliffs"]] == CLIFFS
    assert j["episodes"] == 2 and j["seed"] == 1 and j["horizon"] == 1
    assert j["starts"] == [OBS.astype(np.float64).tolist()] * 2
    assert np.isnan(s.j_tilde_h).all() and (s.failure_rate == 0).all()
    assert (tmp_path / "scan" / "scan.png").exists()
    np.testing.assert_array_equal(s.steps, [0, 0.125, 0.25, 0.375, 0.5])


def test_every_scan_points_return_is_sb3s_own(td3):
    model, run = td3
    s = rlscape.scan(run, env=lambda: gym.make("Pendulum-v1"), grid=3, max_step=1.0, episodes=2, seed=7,
                     horizon=60, n_envs=4)
    plan = _rlscape.scan_points(str(run), 3, 1.0, "final")
    k, n = s.mean_return.shape
    assert (k, n) == (len(rlscape.load_run(run).step), 3)
    np.testing.assert_array_equal(s.gradient_norm, plan["gradient_norm"])
    assert (s.gradient_norm > 0).all()
    for r in range(k):
        for c in range(n):
            load_actor(model, plan["points"][r * n + c])
            want = np.mean([sb3_return(model, "Pendulum-v1", 7 + e, 60)[0] for e in range(2)])
            assert abs(s.mean_return[r, c] - want) <= 1e-6 * abs(want), (r, c, s.mean_return[r, c], want)
    # step 0 is the snapshot itself; the step moves the policy
    assert np.ptp(s.mean_return, axis=1).max() > 1e-3


def test_scan_points_step_along_each_snapshots_direction(td3):
    _, run = td3
    plan = _rlscape.scan_points(str(run), 4, 0.6, "final")
    w = np.asarray(rlscape.load_run(run).snapshots["actor"], dtype=np.float64)
    p = plan["points"].reshape(len(w), 4, -1)
    np.testing.assert_array_equal(p[:, 0], w)
    # equal steps along one direction per snapshot: w + s·d, s = 0, 0.2, 0.4, 0.6
    d = (p[:, 3] - p[:, 0]) / 0.6
    for j, sj in enumerate([0.0, 0.2, 0.4, 0.6]):
        np.testing.assert_allclose(p[:, j], w + sj * d, rtol=0, atol=1e-12)


def test_a_run_without_a_plant_needs_env(td3):
    _, run = td3
    with pytest.raises(ValueError, match="env: a gradient scan needs a plant"):
        rlscape.scan(run, grid=3)
    with pytest.raises(ValueError, match="env: a return surface needs a plant"):
        rlscape.surface(run, grid=3)
