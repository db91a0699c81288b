"""The chapter-4 actor step against PyTorch (issue 15, oracle 4): E_a = ½J(x, π(x))², its
gradient by autograd through the critic (∂J/∂u) and the actor, `actor_l2`·w added before the
gradient-norm clip (torch.nn.utils.clip_grad_norm_), then torch.optim.Adam, its state carried
over several steps. A run of 4 one-step episodes: each episode's actor update uses the critic
as that step left it (its snapshot) at the state the step reached (its reference batch), so
the actor's snapshots replay in PyTorch from the first alone."""

import json
import subprocess

import pytest

from test_runs import REPO, rlscape_bin

torch = pytest.importorskip("torch")
from safetensors.numpy import load_file  # noqa: E402

EPISODES = 4


def mlp(net):
    """The run's NET as an nn.Sequential in float64 (tanh hidden, tanh × scale output)."""
    mods = []
    layers = net["layers"]
    for k, (i, o) in enumerate(zip(layers[:-1], layers[1:])):
        mods.append(torch.nn.Linear(i, o, dtype=torch.float64))
        if k + 2 < len(layers):
            assert net["hidden_activation"] == "tanh"
            mods.append(torch.nn.Tanh())
    seq = torch.nn.Sequential(*mods)
    out = net["output_activation"]
    scale = net["output_scale"]
    return seq, (lambda y: scale * torch.tanh(y)) if out == "tanh" else (lambda y: y)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("ch4") / "run"
    subprocess.run(
        [rlscape_bin(), "train", str(REPO / "configs" / "ch4-adhdp-basic.toml"), "--out", str(d),
         "--set", f"adhdp.episodes={EPISODES}", "--set", "plant.max_steps=1",
         "--set", "adhdp.critic_hidden=[16, 16]", "--set", "adhdp.actor_hidden=[8, 8]",
         "--set", "adhdp.noise_sigma=0.0", "--set", "adhdp.noise_sigma_final=0.0",
         "--set", "adhdp.actor_l2=0.05", "--set", "adhdp.grad_clip=0.1265", "--set", "adhdp.actor_lr=0.003",
         "--set", f"record.reference_episodes={list(range(1, EPISODES + 1))}", "--no-figures"],
        check=True, capture_output=True,
    )
    return d


def test_the_actor_steps_replay_in_pytorch(run):
    m = json.loads((run / "run.json").read_text())
    cfg = m["config"]["adhdp"]
    snaps = load_file(str(run / "snapshots.safetensors"))
    actor, a_out = mlp(m["analysis"]["networks"]["actor"])
    critic, c_out = mlp(m["analysis"]["networks"]["critic"])
    vec = lambda a: torch.tensor(a, dtype=torch.float64)
    torch.nn.utils.vector_to_parameters(vec(snaps["actor"][0]), actor.parameters())
    opt = torch.optim.Adam(actor.parameters(), lr=cfg["actor_lr"])
    clipped = 0
    for k in range(1, EPISODES + 1):
        torch.nn.utils.vector_to_parameters(vec(snaps["critic"][k]), critic.parameters())
        for p in critic.parameters():
            p.requires_grad_(False)
        x = vec(load_file(str(run / "reference" / f"episode-{k}.safetensors"))["next_states"][0])
        opt.zero_grad()
        u = a_out(actor(x))
        j = c_out(critic(torch.cat([x, u])))[0]
        (0.5 * j * j).backward()
        with torch.no_grad():
            for p in actor.parameters():
                p.grad += cfg["actor_l2"] * p  # L2 before the clip
        norm = torch.nn.utils.clip_grad_norm_(actor.parameters(), cfg["grad_clip"])
        clipped += int(norm > cfg["grad_clip"])
        opt.step()
        got = torch.nn.utils.parameters_to_vector(actor.parameters()).detach().numpy()
        want = snaps["actor"][k]
        err = abs(got - want).max()
        assert err < 1e-12, f"episode {k}: actor differs from PyTorch's by {err:e}"
        assert abs(want - snaps["actor"][k - 1]).max() > 1e-4, "the actor moved"
    # the clip acted on some steps and not on others
    assert 0 < clipped < EPISODES, clipped
