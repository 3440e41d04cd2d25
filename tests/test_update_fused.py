"""The fused update (``SACFAELoss.fused_forward``) against its oracle, stock TorchRL ``SACLoss``
(``SACFAELoss.reference_forward``): same losses, diagnostics and gradients within float tolerance,
for every encoder, with terminal transitions and both critic losses; and its two building blocks
(the stacked twin critic, the closed-form TanhNormal draw) against what they replace; and the
trainer's faster steps (``torch.compile``, one CUDA graph) against the eager step."""

import copy

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

import sacfae.loss
from sacfae.loss import LOSS_KEYS, SACFAELoss, TargetUpdater, make_optimizer, set_learning_rate, total_loss
from sacfae.config import LossConfig
from sacfae.modules import factories as mf
from sacfae.modules.heads import DeviceTanhNormal, make_actor, make_critic, tanh_normal_rsample
from sacfae.trainer import make_update_step

IN_SHAPE = (4, 16, 24)
STATE_DIM, ACTION_DIM, FEATURES = 9, 4, 16
SCALE = tuple([0.05] * STATE_DIM)


def build(name="fae", loss_function="l2", goal_direction=True, device="cpu", critic_layer_norm=False):
    """The same networks (initialised on the CPU from seed 0) on any ``device``."""
    torch.manual_seed(0)
    spec = Bounded(-1.0, 1.0, (ACTION_DIM,), device=device)
    kw = {"stages": 2} if name == "fae" else {}
    encoder = mf.make_encoder_module(name, IN_SHAPE, FEATURES, **kw).to(device)
    decoder = mf.make_decoder_module(name, IN_SHAPE, FEATURES, **kw)  # None: no decoder (CNN, ViT)
    decoder = decoder.to(device) if decoder is not None else None
    heads = {"hidden": 32, "depth": 2, "measurement_dim": 8, "state_scale": SCALE, "goal_direction": goal_direction}
    actor = make_actor(FEATURES, STATE_DIM, Bounded(-1.0, 1.0, (ACTION_DIM,)), **heads).to(device)
    critic = make_critic(FEATURES, STATE_DIM, ACTION_DIM, layer_norm=critic_layer_norm, **heads).to(device)
    loss = SACFAELoss(encoder, actor, critic, decoder, action_spec=spec,
                      config=LossConfig(loss_function=loss_function))
    loss.updater = TargetUpdater(loss, tau_encoder=0.025, tau_qvalue=0.005, interval=1)
    # Targets that differ from the online nets, so a mix-up of the two would show.
    with torch.no_grad():
        for p in loss.target_encoder.parameters():
            p.add_(0.05 * torch.randn_like(p))
        for p in loss.sac.target_qvalue_network_params.values(True, True):
            p.add_(0.05 * torch.randn_like(p))
        if critic_layer_norm:  # the LayerNorms' affine away from (1, 0), different per head
            for key, p in loss.sac.qvalue_network_params.items(True, True):
                if ".1." in ".".join(key) or ".4." in ".".join(key):
                    p.add_(0.3 * torch.randn_like(p))
    return loss


def batch(b=12, seed=1, device="cpu"):
    g = torch.Generator().manual_seed(seed)
    terminated = torch.zeros(b, 1, dtype=torch.bool)
    terminated[:3] = True
    return TensorDict({
        "depth": torch.rand(b, *IN_SHAPE, generator=g),
        "state": torch.randn(b, STATE_DIM, generator=g) * 5,
        "action": torch.rand(b, ACTION_DIM, generator=g) * 2 - 1,
        "next": {
            "depth": torch.rand(b, *IN_SHAPE, generator=g),
            "state": torch.randn(b, STATE_DIM, generator=g) * 5,
            "reward": torch.randn(b, 1, generator=g),
            "done": terminated.clone(),
            "terminated": terminated,
        },
    }, [b]).to(device)


def assert_same_losses(forward, reference, seed):
    """``forward`` and ``reference`` give the same loss terms from the same RNG state."""
    torch.manual_seed(seed)
    out = forward(batch())
    torch.manual_seed(seed)
    ref = reference(batch())
    for key in LOSS_KEYS:
        torch.testing.assert_close(out[key], ref[key])


def losses_and_grads(loss, forward, data):
    """One call from the same state and the same RNG: the loss terms and every gradient."""
    state = copy.deepcopy(loss.state_dict())
    loss.load_state_dict(state)
    loss.train()
    torch.manual_seed(7)
    out = forward(data)
    params = [p for group in loss.parameter_groups().values() for p in group]
    grads = torch.autograd.grad(total_loss(out), params, allow_unused=True)
    loss.load_state_dict(state)  # BatchNorm statistics moved: start the other path from here
    return out.detach(), grads


def assert_same_update(loss, forward, reference, data, *, grad_rtol, atol=1e-6):
    """``forward`` gives ``reference``'s loss terms (rtol 1e-5) and gradients (``grad_rtol``)."""
    ref, ref_grads = losses_and_grads(loss, reference, data)
    new, new_grads = losses_and_grads(loss, forward, data)
    for key in ref.keys():
        torch.testing.assert_close(new[key], ref[key], rtol=1e-5, atol=atol,
                                   msg=lambda m, key=key: f"{key}: {m}")
    assert len(new_grads) == len(ref_grads)
    for i, (g_new, g_ref) in enumerate(zip(new_grads, ref_grads)):
        assert (g_new is None) == (g_ref is None), i
        if g_ref is not None:
            torch.testing.assert_close(g_new, g_ref, rtol=grad_rtol, atol=atol,
                                       msg=lambda m, i=i: f"gradient {i}: {m}")


@pytest.mark.parametrize("name", ["fae", "rae", "cnn", "vit"])
@pytest.mark.parametrize("loss_function", ["l2", "smooth_l1"])
def test_fused_update_matches_stock_sacloss(name, loss_function):
    loss = build(name, loss_function)
    assert loss.fused
    data = batch()
    assert_same_update(loss, loss.fused_forward, loss.reference_forward, data, grad_rtol=1e-4)


def test_fused_update_with_critic_layer_norm_matches_stock_sacloss():
    loss = build("fae", critic_layer_norm=True)
    qnet = loss.sac.qvalue_network.module
    assert sum(isinstance(m, torch.nn.LayerNorm) for m in qnet.mlp) == 2
    assert_same_update(loss, loss.fused_forward, loss.reference_forward, batch(), grad_rtol=1e-4)


def test_fused_update_keeps_the_batchnorm_statistics_of_the_reference():
    loss = build("fae")
    data = batch()
    torch.manual_seed(7)
    loss.train()
    start = copy.deepcopy(loss.state_dict())
    loss.reference_forward(data)
    ref = copy.deepcopy(loss.state_dict())
    loss.load_state_dict(start)
    torch.manual_seed(7)
    loss.fused_forward(data)
    for key, value in loss.state_dict().items():
        torch.testing.assert_close(value, ref[key], msg=key)


def test_forward_is_the_fused_path_and_each_term_keeps_its_routing(monkeypatch):
    loss = build("fae")
    assert_same_losses(loss, loss.fused_forward, 3)

    def refused(batch):
        raise AssertionError("forward took the stock-SACLoss path")

    monkeypatch.setattr(loss, "reference_forward", refused)
    loss(batch())  # sacfae's own heads: the fused path, never the stock one
    # The actor loss alone reaches the actor only (not the encoder, not the Q heads).
    loss.zero_grad(set_to_none=True)
    loss(batch())["loss_actor"].backward()
    touched = {name for name, ps in loss.parameter_groups().items()
               if any(p.grad is not None and p.grad.abs().sum() > 0 for p in ps)}
    assert touched == {"actor"}


@pytest.mark.parametrize("critic_layer_norm", [False, True])
def test_stacked_critic_equals_each_head_alone(critic_layer_norm):
    loss = build("fae", critic_layer_norm=critic_layer_norm)
    qnet = loss.sac.qvalue_network.module  # structure only (SACLoss keeps its weights apart)
    params = {k: loss.sac.qvalue_network_params.get(key) for k, key in loss._q_keys}
    g = torch.Generator().manual_seed(2)
    latent, state = torch.randn(5, FEATURES, generator=g), torch.randn(5, STATE_DIM, generator=g)
    action = torch.rand(5, ACTION_DIM, generator=g)
    stacked = qnet.stacked_forward(params, latent, state, action)
    assert stacked.shape == (2, 5, 1)
    for head in range(2):
        head_critic = loss.trained_critic(head).module
        torch.testing.assert_close(stacked[head], head_critic(latent, state, action), rtol=1e-6, atol=1e-6)
    if critic_layer_norm:  # the two heads' LayerNorm affines differ, and the stacked path reads each
        ln = [k for k in params if k.startswith("mlp.1.")]
        assert ln and all(not torch.equal(params[k][0], params[k][1]) for k in ln)


@pytest.mark.parametrize("bounds", [(-1.0, 1.0), (torch.tensor([-1.0, -2.0, 0.0, -0.5]),
                                                  torch.tensor([1.0, 2.0, 3.0, 0.5]))])
def test_closed_form_tanh_normal_is_torchrl_tanh_normal(bounds):
    low, high = (torch.as_tensor(b, dtype=torch.float32).expand(ACTION_DIM) for b in bounds)
    g = torch.Generator().manual_seed(4)
    loc = (torch.randn(64, ACTION_DIM, generator=g) * 3).requires_grad_(True)  # saturating tanh too
    scale = (torch.rand(64, ACTION_DIM, generator=g) + 0.05).requires_grad_(True)
    torch.manual_seed(11)
    unit = bool((low == -1).all() and (high == 1).all())
    action, log_prob = tanh_normal_rsample(loc, scale, *((None, None) if unit else (low, high)))
    torch.manual_seed(11)
    dist = DeviceTanhNormal(loc, scale, low=low.clone(), high=high.clone())
    ref_action, ref_log_prob = dist.rsample_and_log_prob()
    torch.testing.assert_close(action, ref_action)
    torch.testing.assert_close(log_prob, ref_log_prob, rtol=1e-5, atol=1e-5)
    g_new = torch.autograd.grad((action.sum() + log_prob.sum()), (loc, scale))
    g_ref = torch.autograd.grad((ref_action.sum() + ref_log_prob.sum()), (loc, scale))
    for a, b in zip(g_new, g_ref):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5)


def test_foreign_heads_fall_back_to_stock_sacloss():
    from torchrl.modules import MLP, ValueOperator

    class Cat(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.net = MLP(in_features=FEATURES + STATE_DIM + ACTION_DIM, out_features=1, depth=1, num_cells=8)

        def forward(self, latent, state, action):
            return self.net(torch.cat([latent, state, action], -1))

    torch.manual_seed(0)
    spec = Bounded(-1.0, 1.0, (ACTION_DIM,))
    encoder = mf.make_encoder_module("cnn", IN_SHAPE, FEATURES)
    actor = make_actor(FEATURES, STATE_DIM, spec, hidden=16, depth=1, measurement_dim=8)
    critic = ValueOperator(Cat(), in_keys=["latent", "state", "action"])
    foreign = SACFAELoss(encoder, actor, critic, None, action_spec=spec)
    assert not foreign.fused
    assert_same_losses(foreign, foreign.reference_forward, 5)


def exact_cudnn():
    """cuDNN in fp32 (no TF32, whose 10-bit mantissa differs between two layouts of the same
    convolution by ~1e-3) with deterministic algorithms: two paths of the same maths then agree
    to float rounding. No effect on a CPU."""
    return torch.backends.cudnn.flags(enabled=True, benchmark=False, deterministic=True, allow_tf32=False)


def drawless_rsample(loc, scale, low=None, high=None):
    """The actor's sample with a fixed ε (spread over [−2, 2]) for the random draw."""
    eps = torch.linspace(-2.0, 2.0, loc.numel(), device=loc.device, dtype=loc.dtype).reshape(loc.shape)
    return tanh_normal_rsample(loc, scale, low, high, eps=eps)


@pytest.mark.parametrize("device", [pytest.param("cpu", marks=pytest.mark.slow),
                                    pytest.param("cuda", marks=pytest.mark.gpu)])
def test_compiled_update_matches_the_eager_one(device, monkeypatch):
    """``train.compile=true`` (``torch.compile`` of the loss, as the trainer compiles it)
    computes the same losses and gradients as the eager fused update, with inductor's CPU code
    and with its CUDA (Triton) kernels. The actor's two draws get a fixed ε: inductor draws its
    own random numbers, and on CUDA even its ``fallback_random`` option gave another critic loss
    (4.89 against 4.53, H100), so a comparison with draws would not test the maths.
    (:func:`test_compiled_loss_draws_give_the_eager_loss_distribution` tests the draws.)
    Slow on a CPU: compiling the FAE loss takes minutes (9 min beside three trainings)."""
    monkeypatch.setattr(sacfae.loss, "tanh_normal_rsample", drawless_rsample)
    loss = build("fae", device=device)
    data = batch(device=device)
    compiled = torch.compile(loss)
    with exact_cudnn():
        assert_same_update(loss, compiled, loss.fused_forward, data, grad_rtol=1e-3, atol=1e-5)


@pytest.mark.gpu
def test_compiled_loss_draws_give_the_eager_loss_distribution():
    """What ``train.compile=true`` really runs: inductor's own random numbers (no
    ``fallback_random``), so the compiled loss sees other draws than the eager one. Over 64 seeds
    each loss term's mean must agree with the eager mean within 5 standard errors of the
    difference: a wrong distribution of the actor's draws (a scale, a missing tanh correction)
    would move the actor and alpha terms by many."""
    loss = build("fae", device="cuda")
    data = batch(device="cuda")
    compiled = torch.compile(loss)
    loss.eval()  # BatchNorm in inference mode: every call sees the same network
    draws = {"eager": [], "compiled": []}
    with torch.no_grad():
        for seed in range(64):
            for name, fn in (("eager", loss.fused_forward), ("compiled", compiled)):
                torch.manual_seed(seed)
                out = fn(data)
                draws[name].append(torch.stack([out[k].float() for k in LOSS_KEYS]))
    eager, comp = torch.stack(draws["eager"]), torch.stack(draws["compiled"])
    assert comp.std(0).gt(0).any(), "the compiled loss drew the same numbers for every seed"
    se = (eager.var(0) / len(eager) + comp.var(0) / len(comp)).sqrt()
    gap = (eager.mean(0) - comp.mean(0)).abs()
    assert (gap <= 5 * se + 1e-6).all(), dict(zip(LOSS_KEYS, zip(gap.tolist(), se.tolist())))


@pytest.mark.gpu
@pytest.mark.parametrize("compile", [False, True], ids=["eager", "compiled"])
def test_cuda_graph_update_replays_the_eager_updates(compile):
    """``train.cudagraphs=true``: the trainer's whole step (forward, backward, Adam) captured as
    one CUDA graph and replayed does the eager step's updates. Twelve updates from the same
    networks, batches and seed: the first five run eagerly (the graph's warm-up and capture),
    the other seven are replays, whose random draws come from the same generator; every loss
    term of every update and every parameter at the end must agree."""
    steps, losses, params = {}, {}, {}
    batches = [batch(seed=s, device="cuda") for s in range(12)]
    for variant in ("eager", "graph"):
        loss = build("fae", device="cuda")
        optimizer = make_optimizer(loss, lr=3e-4, decoder_weight_decay=1e-7, capturable=True)
        options = {"fallback_random": True} if compile else None
        steps[variant] = make_update_step(loss, optimizer, cudagraphs=variant == "graph",
                                          compile=compile, compile_options=options)
        loss.train()
        torch.manual_seed(11)
        with exact_cudnn():
            out = [steps[variant](b.clone()) for b in batches]
        losses[variant] = torch.stack([torch.stack([o[k].float() for k in LOSS_KEYS]) for o in out])
        params[variant] = [p.detach().clone() for g in loss.parameter_groups().values() for p in g]
    assert steps["graph"].counter == 5, "the graph was not captured"  # then 7 replays
    torch.testing.assert_close(losses["graph"], losses["eager"], rtol=1e-4, atol=1e-5)
    for p_graph, p_eager in zip(params["graph"], params["eager"]):
        torch.testing.assert_close(p_graph, p_eager, rtol=1e-4, atol=1e-5)


@pytest.mark.gpu
def test_a_captured_update_follows_a_changing_learning_rate():
    """``optim.lr_end`` with ``train.cudagraphs=true``: the rate changes before each update
    (:func:`set_learning_rate`, in place in a tensor) and the replayed graph must use each new
    rate as the eager steps do; a rate baked into the graph at capture would leave the parameters
    elsewhere after the seven replays."""
    params = {}
    batches = [batch(seed=s, device="cuda") for s in range(12)]
    for variant in ("eager", "graph"):
        loss = build("fae", device="cuda")
        optimizer = make_optimizer(loss, lr=1e-3, decoder_weight_decay=1e-7, capturable=True)
        step = make_update_step(loss, optimizer, cudagraphs=variant == "graph")
        loss.train()
        torch.manual_seed(11)
        with exact_cudnn():
            for i, b in enumerate(batches):
                set_learning_rate(optimizer, 1e-3 * 0.7 ** i)
                step(b.clone())
        params[variant] = [p.detach().clone() for g in loss.parameter_groups().values() for p in g]
    for p_graph, p_eager in zip(params["graph"], params["eager"]):
        torch.testing.assert_close(p_graph, p_eager, rtol=1e-4, atol=1e-5)


def test_set_learning_rate_writes_a_capturable_rate_in_place():
    """A capturable Adam gets its rate as a one-element tensor, then only written in place (the
    object a CUDA graph captured); any other optimizer keeps a float."""
    p = torch.nn.Parameter(torch.zeros(3))
    capturable = torch.optim.Adam([p], lr=1e-3, capturable=True)
    set_learning_rate(capturable, 5e-4)
    held = capturable.param_groups[0]["lr"]
    assert isinstance(held, torch.Tensor) and held.item() == pytest.approx(5e-4)
    set_learning_rate(capturable, 2e-4)
    assert capturable.param_groups[0]["lr"] is held and held.item() == pytest.approx(2e-4)
    plain = torch.optim.Adam([p], lr=1e-3)
    set_learning_rate(plain, 2e-4)
    assert plain.param_groups[0]["lr"] == 2e-4
