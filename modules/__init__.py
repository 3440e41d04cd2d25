"""sacfae.modules — the paper's networks (docs/DESIGN.md §5, paper §3.3 and Fig. 3) as plain
``nn.Module``s and TensorDictModules that any TorchRL project can import.

Design::

    focus.py        focus / inverse_focus and Focus / InverseFocus: lossless space-to-depth in
                    YOLOv5's channel order and its exact inverse
    common.py       shared pieces: (C, H, W) checks, shape probing by a dummy forward pass, the
                    Linear -> LayerNorm -> tanh latent head
    fae.py          FocusEncoder / FocusDecoder: the paper's FAE (``stages`` focus stages, default 3
                    for 120x160); ``variant="release"`` for the authors' released layout
    rae.py          RAEEncoder / RAEDecoder (SAC-AE; what its loss must add is documented there) and
                    CNNEncoder (same stack, no decoder)
    vit.py          ViTEncoder (patch embedding + transformer, CLS or mean pooling)
                    Every encoder maps (B, C, H, W) in [0, 1] -> (B, feature_dim) in (-1, 1) and
                    exposes ``feature_dim``; every decoder maps back to (B, C, H, W) in (0, 1)
                    (sigmoid output); flatten sizes come from a dummy forward pass.
    measurement.py  MeasurementEncoder: 2-layer MLP (SiLU) on the state vector -> 128 features
    heads.py        make_actor (ProbabilisticActor, TanhNormal with the spec's bounds, log-std
                    tanh-rescaled into [-10, 2]) and make_critic (ONE Q net; SACLoss makes the
                    twin); each head owns its MeasurementEncoder; MLPs of depth 4 x 1024, SiLU;
                    QNet.stacked_forward runs the twin heads as one batched module and
                    tanh_normal_rsample draws the actor's action in closed form (the fused update)
    factories.py    make_encoder / make_decoder by name ("fae", "rae", "rae_deep", "cnn", "vit") and the
                    TensorDictModule wrappers make_encoder_module / make_decoder_module /
                    make_detach_module with configurable keys; built from shapes passed in
    export.py       DeterministicPolicy (encoder + actor mean action) and export to ONNX /
                    TorchScript for deployment, with an equality check and a latency probe
    compat.py       the project's only use of library internals, each guarded and explained (no
                    public way yet); the lowest layer that needs one, so both sides may import it

Data flow in the agent (keys are defaults and configurable)::

    "depth" (B,4,H,W) --encoder--> "latent" (B,384) --detach--> "latent_detached"
    ["latent_detached", "state" (B,9)] --actor (own MeasurementEncoder)--> "action",
                                                                            "action_log_prob"
    ["latent", "state", "action"] --critic (own MeasurementEncoder)--> "state_action_value" (B, 1)
    "latent" --decoder--> "reconstruction" (B,4,H,W)  (fae, rae only)

The critic's gradient (and the reconstruction loss) trains the encoder; the actor reads a detached
latent (paper §3.3). The critic is one Q net; SACLoss(num_qvalue_nets=2) makes the twin copies,
which is safe because the encoder lives outside it.

Using these modules in another TorchRL project — the rules, each enforced or tested:

- **Specs.** ``make_actor`` accepts a batched env's ``action_spec`` and keeps one unbatched row,
  so ``SACLoss(target_entropy="auto")`` gets −(action dims), not −(envs × action dims).
- **The loss.** ``sacfae.loss.SACFAELoss`` is the shared-encoder SAC loss sacfae trains with, for
  any env with an image key (``depth_key``) and a vector key (whatever the actor and critic read):
  it computes ``"latent"`` (with gradient, for Q and the decoder), ``"latent_detached"`` (actor),
  ``("next", "latent")`` from its **target encoder** and ``("next", "latent_detached")`` from the
  online one, then calls SACLoss's ``qvalue_v2_loss``, ``actor_loss`` (on detached latents) and
  ``alpha_loss``; its settings are a ``sacfae.config.LossConfig``. ``sacfae.loss.TargetUpdater``
  soft-updates the target encoder (τ 0.025 in the paper) and the target Q heads (τ 0.005) every 2
  updates; ``make_optimizer`` builds Adam over its groups.
- **Stock SACLoss.** ``SACLoss.forward`` on these heads is safe too: the critic detaches its latent
  whenever its own parameters are SACLoss's frozen copies (the actor loss), so the actor's loss
  never reaches a shared encoder. You must then write ``("next", "latent")`` and
  ``("next", "latent_detached")`` yourself (and keep a target encoder if you want one).
- **Collector and replay keys.** The acting policy (encoder → detach → actor) writes
  ``"latent"``, ``"latent_detached"``, ``"loc"``, ``"scale"`` and ``"action_log_prob"`` besides
  ``"action"``: exclude them before ``replay.extend`` (the loss recomputes latents from the
  images; stored latents would be stale and cost memory).
- **BatchNorm.** The FAE encoder has BatchNorm: in ``train()`` mode the envs of a batch are
  normalised together, so one env's action would depend on the others'. Put the encoder in
  ``eval()`` while collecting or evaluating and in ``train()`` only for the updates.
- **The trained critic.** ``SACLoss`` trains copies of the critic module it is given; that module
  keeps its initial weights. ``SACFAELoss.trained_critic(i)`` returns head ``i`` with the trained
  parameters.

Example: a foreign TorchRL SAC pipeline (own env, these modules, the loss, TorchRL's replay and
collector); ``tests/test_modules_foreign.py`` runs it and checks that it learns::

    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictSequential
    from torchrl.collectors import Collector
    from torchrl.data import Bounded, Composite, LazyTensorStorage, ReplayBuffer, Unbounded
    from torchrl.envs import EnvBase
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from sacfae.config import LossConfig
    from sacfae.loss import SACFAELoss, TargetUpdater, make_optimizer, total_loss
    from sacfae.modules import (make_actor, make_critic, make_decoder_module, make_detach_module,
                                make_encoder_module)


    class BrightSideEnv(EnvBase):
        # Push a[0] toward the bright half of a 4x16x16 image (+1 right, -1 left); 5 steps.

        def __init__(self, num_envs=4, seed=0):
            super().__init__(batch_size=[num_envs])
            n = num_envs
            self.observation_spec = Composite(pixels=Bounded(0.0, 1.0, (n, 4, 16, 16)),
                                              vec=Unbounded((n, 2)), shape=(n,))
            self.action_spec = Bounded(-1.0, 1.0, (n, 2))
            self.reward_spec = Unbounded((n, 1))
            self._set_seed(seed)

        def _set_seed(self, seed):
            self.rng = torch.Generator().manual_seed(int(seed or 0))

        def _observe(self):
            n = self.batch_size[0]
            img = 0.2 * torch.rand(n, 4, 16, 16, generator=self.rng)
            img[self.side > 0, :, :, 8:] += 0.8
            img[self.side < 0, :, :, :8] += 0.8
            vec = torch.stack([self.t / 5.0, torch.zeros(n)], -1)
            return {"pixels": img, "vec": vec}

        def _reset(self, td):
            n = self.batch_size[0]
            mask = torch.ones(n, dtype=torch.bool) if td is None or "_reset" not in td.keys() else td["_reset"].reshape(n)
            if not hasattr(self, "side"):
                self.side, self.t = torch.ones(n), torch.zeros(n)
            new_side = torch.where(torch.rand(n, generator=self.rng) < 0.5, -1.0, 1.0)
            self.side = torch.where(mask, new_side, self.side)
            self.t = torch.where(mask, 0.0, self.t)
            done = torch.zeros(n, 1, dtype=torch.bool)
            return TensorDict({**self._observe(), "done": done, "terminated": done.clone()}, [n])

        def _step(self, td):
            a = td["action"]
            reward = a[:, 0] * self.side - 0.1 * a[:, 1] ** 2
            self.t = self.t + 1
            self.side = torch.where(torch.rand(len(self.t), generator=self.rng) < 0.3, -self.side, self.side)
            done = (self.t >= 5)[:, None]
            return TensorDict({**self._observe(), "reward": reward[:, None], "done": done,
                               "terminated": torch.zeros_like(done)}, td.batch_size)


    torch.manual_seed(0)
    env = BrightSideEnv(num_envs=4)
    shape, features = (4, 16, 16), 32
    # Keys are yours: the image is "pixels", the vector "vec". The encoder lives OUTSIDE actor and critic.
    encoder = make_encoder_module("fae", shape, features, in_key="pixels", out_key="latent", stages=2)
    decoder = make_decoder_module("fae", shape, features, in_key="latent", out_key="reconstruction", stages=2)
    actor = make_actor(features, 2, env.action_spec, latent_key="latent_detached", state_key="vec",  # a batched
                       hidden=64, depth=2, measurement_dim=16)                                        # spec is fine
    critic = make_critic(features, 2, 2, latent_key="latent", state_key="vec", hidden=64, depth=2, measurement_dim=16)
    policy = TensorDictSequential(encoder, make_detach_module("latent", "latent_detached"), actor)
    # The loss sacfae trains with: critic + reconstruction train the encoder, the actor reads a
    # detached latent, a target encoder (soft rate 0.025) and target Q heads (0.005) every 2 updates.
    loss = SACFAELoss(encoder, actor, critic, decoder, action_spec=actor.spec, depth_key="pixels",
                      config=LossConfig(alpha_init=0.1))
    updater = TargetUpdater(loss, tau_encoder=0.025, tau_qvalue=0.005, interval=2)
    optimizer = make_optimizer(loss, lr=1e-3, decoder_weight_decay=1e-7)
    replay = ReplayBuffer(storage=LazyTensorStorage(4_000), batch_size=64)
    # What the policy writes besides the action is not a transition: keep it out of the replay.
    intermediate = ["latent", "latent_detached", "loc", "scale", "action_log_prob"]
    collector = Collector(env, policy, frames_per_batch=40, total_frames=40 * 40,
                          auto_register_policy_transforms=False)
    encoder.eval()  # act with BatchNorm's running statistics: envs of one batch stay independent
    for i, data in enumerate(collector):
        replay.extend(data.reshape(-1).exclude(*intermediate))
        if len(replay) >= 200:
            encoder.train()  # train mode only for the updates
            for _ in range(20):
                total_loss(loss(replay.sample())).backward()
                optimizer.step()
                optimizer.zero_grad()
                updater.step()
            encoder.eval()
        collector.update_policy_weights_()
    collector.shutdown()
    critic_trained = loss.trained_critic(0)  # SACLoss trained copies of `critic`; here is head 0 back


    def rollout_return(act):
        env.set_seed(123)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            return float(env.rollout(5, act).get(("next", "reward")).sum(1).mean())


    best_return = 5.0
    greedy_return = rollout_return(policy)
    random_return = rollout_return(None)

"""

from .factories import (
    ENCODERS,
    BatchFlatten,
    Detach,
    make_decoder,
    make_decoder_module,
    make_detach_module,
    make_encoder,
    make_encoder_module,
)
from .export import DeterministicPolicy, export_policy, load_exported
from .fae import FocusDecoder, FocusEncoder
from .focus import Focus, InverseFocus, focus, inverse_focus
from .heads import ActorNet, QNet, make_actor, make_critic
from .measurement import MeasurementEncoder
from .rae import CNNEncoder, RAEDecoder, RAEEncoder
from .vit import ViTEncoder

__all__ = [
    "ENCODERS",
    "ActorNet",
    "BatchFlatten",
    "CNNEncoder",
    "Detach",
    "DeterministicPolicy",
    "Focus",
    "FocusDecoder",
    "FocusEncoder",
    "InverseFocus",
    "MeasurementEncoder",
    "QNet",
    "RAEDecoder",
    "RAEEncoder",
    "ViTEncoder",
    "export_policy",
    "focus",
    "inverse_focus",
    "load_exported",
    "make_actor",
    "make_critic",
    "make_decoder",
    "make_decoder_module",
    "make_detach_module",
    "make_encoder",
    "make_encoder_module",
]
