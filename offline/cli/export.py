"""`racer export`: a training checkpoint to an ONNX policy carrying its contract."""

from __future__ import annotations

import argparse
import json

from offline.learning.export import TOLERANCE, export_checkpoint


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("checkpoint", help="a checkpoint of `racer train` (DIR/checkpoint.pt or "
                                           "DIR/policy.pt), or DIR (its checkpoint.pt, else its policy.pt)")
    parser.add_argument("--out", required=True, help="the ONNX policy to write, e.g. models/td3.onnx")


def run(args: argparse.Namespace) -> int:
    path = export_checkpoint(args.checkpoint, args.out)
    from onboard.control.policy import Policy

    contract = Policy(path).contract
    keys = ("algorithm", "training_preset", "training_noise", "training_seed")
    shown = {k: contract.metadata.get(k) for k in keys}
    print(f"wrote {path}: {json.dumps(shown)}; onnxruntime matches torch within {TOLERANCE:g}")
    return 0
