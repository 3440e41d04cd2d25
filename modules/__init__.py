"""sacfae.modules — the paper's networks (SPEC §5, paper §3.3 and Fig. 3) as plain ``nn.Module``s
and TensorDictModules that any TorchRL project can import.

Design::

    focus.py        Focus (lossless space-to-depth, YOLOv5 channel order) and its exact inverse
    encoders.py     FocusEncoder / FocusDecoder (the paper's FAE; ``variant="release"`` for the
                    authors' released layout), RAEEncoder / RAEDecoder (SAC-AE), CNNEncoder,
                    ViTEncoder. Every encoder maps (B, C, H, W) in [0, 1] -> (B, feature_dim)
                    and exposes ``feature_dim``; flatten sizes come from a dummy forward pass.
    measurement.py  MeasurementEncoder: 2-layer MLP on the state vector -> 128 features
    heads.py        make_actor (ProbabilisticActor, TanhNormal, log-std in [-10, 2]) and
                    make_critic (twin Q over [encoder, measurement, action]); MLPs of 4 x 1024
                    units with SiLU
    factories.py    make_encoder(name, ...) and TensorDictModule wrappers with configurable
                    in/out keys; everything is built from specs or shapes passed in

Data flow in the agent (keys are defaults and configurable)::

    "depth" (B,4,H,W) --encoder--> "latent" (B,384) --detach--> "latent_detached" --actor-->
    "state" (B,9) ----measurement--> "measurement" (B,128)                       "action"
    ["latent", "measurement", "action"] --critic--> "state_action_value" (B, 2) (twin Q)

The critic's gradient trains the encoder; the actor reads a detached latent (paper §3.3).
"""
