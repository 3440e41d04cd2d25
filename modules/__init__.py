"""sacfae.modules — the paper's networks (SPEC §5, paper §3.3 and Fig. 3) as plain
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
                    twin); each head owns its MeasurementEncoder; MLPs of depth 4 x 1024, SiLU
    factories.py    make_encoder / make_decoder by name ("fae", "rae", "cnn", "vit") and the
                    TensorDictModule wrappers make_encoder_module / make_decoder_module /
                    make_detach_module with configurable keys; built from shapes passed in
    export.py       DeterministicPolicy (encoder + actor mean action) and export to ONNX /
                    TorchScript for deployment, with an equality check and a latency probe

Data flow in the agent (keys are defaults and configurable)::

    "depth" (B,4,H,W) --encoder--> "latent" (B,384) --detach--> "latent_detached"
    ["latent_detached", "state" (B,9)] --actor (own MeasurementEncoder)--> "action",
                                                                            "action_log_prob"
    ["latent", "state", "action"] --critic (own MeasurementEncoder)--> "state_action_value" (B, 1)
    "latent" --decoder--> "reconstruction" (B,4,H,W)  (fae, rae only)

The critic's gradient (and the reconstruction loss) trains the encoder; the actor reads a detached
latent (paper §3.3). The critic is one Q net; SACLoss(num_qvalue_nets=2) makes the twin copies,
which is safe because the encoder lives outside it.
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
