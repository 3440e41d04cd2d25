"""The one depth <-> uint8 pair (envs/depth_codec.py) and the consumers that must use it."""

import ast
import pathlib

import numpy as np
import torch

from sacfae.envs.depth_codec import depth_to_uint8, uint8_to_depth

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_round_trip_error_is_at_most_half_a_step_and_inputs_are_clamped():
    d = torch.linspace(-0.1, 1.1, 10_001)
    q = depth_to_uint8(d)
    assert q.dtype == torch.uint8 and int(q[0]) == 0 and int(q[-1]) == 255
    back = uint8_to_depth(q)
    assert back.dtype == torch.float32
    assert (back - d.clamp(0, 1)).abs().max() <= 0.5 / 255 + 1e-7
    assert int(depth_to_uint8(torch.tensor(0.999))) == 255  # rounds, never truncates


def test_numpy_in_numpy_out_and_metres_with_far():
    q = np.array([[0, 51, 255]], dtype=np.uint8)
    metres = uint8_to_depth(q, far=15.0)
    assert isinstance(metres, np.ndarray) and metres.dtype == np.float32
    np.testing.assert_array_equal(metres, q.astype(np.float32) / 255.0 * 15.0)
    assert isinstance(depth_to_uint8(np.array([0.5], dtype=np.float32)), np.ndarray)


def test_no_other_module_writes_its_own_255_conversion():
    offenders = []
    for path in [*ROOT.glob("sacfae/**/*.py"), *ROOT.glob("envs/*.py"), *ROOT.glob("recipes/*.py")]:
        if path.name == "depth_codec.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div))
                    and any(isinstance(v, ast.Constant) and v.value in (255, 255.0) for v in (node.left, node.right))):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in ("mul", "div")
                    and any(isinstance(a, ast.Constant) and a.value in (255, 255.0) for a in node.args)):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not offenders, f"depth <-> uint8 written outside envs/depth_codec.py: {offenders}"
