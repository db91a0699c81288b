"""Return surfaces on Gymnasium environments (issue 33, part 1), against Stable-Baselines3 itself:
SB3's SAC and TD3 on Pendulum-v1 and on MuJoCo's InvertedPendulum-v5, recorded by the callback;
`rlscape.surface(run, env=...)` scores a 7×7 plane with 2 seeded episodes a point, and every
point's mean return must equal the same episodes flown by SB3's own `predict(deterministic=True)`
with the perturbed weights loaded into its actor, to 1e-6 relative."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC, TD3

import rlscape
from rlscape.sb3 import RlscapeCallback

GRID, EPISODES = 7, 2
CASES = {
    "sac-pendulum": (SAC, "Pendulum-v1", None),
    "td3-pendulum": (TD3, "Pendulum-v1", None),
    "sac-invertedpendulum": (SAC, "InvertedPendulum-v5", 200),
    "td3-invertedpendulum": (TD3, "InvertedPendulum-v5", 200),
}


def load_actor(model, w):
    """rlscape's actor row into SB3's deterministic actor: TD3's `actor.mu` in nn.Linear order;
    SAC's latent layers, then the mean's rows and bias out of the stacked mean/log-std head."""
    w = np.asarray(w)
    if isinstance(model, TD3):
        th.nn.utils.vector_to_parameters(th.as_tensor(w, dtype=th.float32), model.actor.mu.parameters())
        return
    latent = list(model.actor.latent_pi.parameters())
    n = sum(p.numel() for p in latent)
    th.nn.utils.vector_to_parameters(th.as_tensor(w[:n], dtype=th.float32), latent)
    mu = model.actor.mu
    m, h = mu.weight.shape
    head = w[n:n + 2 * m * h].reshape(2 * m, h)
    with th.no_grad():
        mu.weight.copy_(th.as_tensor(head[:m], dtype=th.float32))
        mu.bias.copy_(th.as_tensor(w[n + 2 * m * h:][:m], dtype=th.float32))


def sb3_return(model, env_id, seed, horizon):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        a, _ = model.predict(obs, deterministic=True)
        obs, r, terminated, truncated, _ = env.step(a)
        total, steps = total + float(r), steps + 1
        if terminated or truncated or (horizon is not None and steps >= horizon):
            return total, steps, terminated


@pytest.mark.parametrize("case", list(CASES))
def test_every_points_return_is_sb3s_own(case, tmp_path):
    cls, env_id, horizon = CASES[case]
    model = cls("MlpPolicy", env_id, seed=0, device="cpu", learning_starts=100,
                policy_kwargs=dict(net_arch=[32, 32]))
    model.learn(600, callback=RlscapeCallback(tmp_path / "run", snapshot_every=100))
    s = rlscape.surface(tmp_path / "run", env=lambda: gym.make(env_id), grid=GRID, episodes=EPISODES,
                        horizon=horizon, n_envs=6, seed=5)
    assert s.mean_return.shape == (GRID, GRID) and s.seeds == [5, 6]
    # the plane is the actor landscape's, point for point
    land = rlscape.landscape(tmp_path / "run", net="actor", grid=GRID)
    np.testing.assert_array_equal(s.alpha, land.alpha)
    np.testing.assert_array_equal(s.center, land.center)
    spread = []
    for i in range(GRID):
        for j in range(GRID):
            load_actor(model, s.center + s.alpha[i] * s.delta + s.beta[j] * s.eta)
            flown = [sb3_return(model, env_id, sd, horizon) for sd in s.seeds]
            want = np.mean([f[0] for f in flown])
            assert abs(s.mean_return[i, j] - want) <= 1e-6 * abs(want), (case, i, j, s.mean_return[i, j], want)
            assert [f[1] for f in flown] == list(s.steps[i, j]), (case, i, j)
            assert s.termination_rate[i, j] == np.mean([f[2] for f in flown])
            spread.append(want)
    # a surface that is not flat: the plane moves the policy
    assert np.ptp(spread) > 1e-3 * max(1.0, abs(np.mean(spread))), case


def test_bad_arguments_get_one_error(tmp_path):
    model = TD3("MlpPolicy", "Pendulum-v1", seed=0, device="cpu", learning_starts=50, policy_kwargs=dict(net_arch=[8]))
    model.learn(150, callback=RlscapeCallback(tmp_path / "run", snapshot_every=50))
    for kw, msg in [(dict(grid=2), "grid = 2"), (dict(episodes=0), "episodes = 0"),
                    (dict(env=lambda: gym.make("CartPole-v1")), "observations")]:
        args = dict(env=lambda: gym.make("Pendulum-v1"), grid=3, episodes=1) | kw
        with pytest.raises(ValueError, match=msg):
            rlscape.surface(tmp_path / "run", **args)


def test_out_writes_the_commands_files(tmp_path):
    """With out=, the files `rlscape surface` writes for a plant: surface.json and
    surface.safetensors holding the returned surface, every actor snapshot scored, the figures."""
    from safetensors.numpy import load_file
    import json

    model = TD3("MlpPolicy", "Pendulum-v1", seed=0, device="cpu", learning_starts=50, policy_kwargs=dict(net_arch=[16]))
    model.learn(300, callback=RlscapeCallback(tmp_path / "run", snapshot_every=100))
    s = rlscape.surface(tmp_path / "run", env=lambda: gym.make("Pendulum-v1"), grid=5, episodes=2, out=tmp_path / "s")
    j = json.load(open(tmp_path / "s" / "surface.json"))
    t = load_file(str(tmp_path / "s" / "surface.safetensors"))
    np.testing.assert_array_equal(t["mean_return"], s.mean_return)
    np.testing.assert_array_equal(t["failure_rate"], s.termination_rate)
    assert len(j["trajectory_return"]) == len(rlscape.load_run(tmp_path / "run").step)
    # the reference snapshot's own score is the plane's centre (the same weights, the same episodes)
    assert j["return_at_reference"] == s.mean_return[2, 2]
    assert j["episodes"] == 2 and j["horizon"] == 200 and len(j["starts"]) == 2
    for f in ("surface.png", "return.png", "side_by_side.png"):
        assert (tmp_path / "s" / f).exists(), f
