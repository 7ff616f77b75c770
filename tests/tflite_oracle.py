"""Google's TFLite runtime as the oracle for src/tflite (driven by tests/tflite_oracle.rs).

Usage: tflite_oracle.py SPEC.json

SPEC: {"model": PATH, "kernels": "builtin" | "xnnpack", "out_dir": DIR,
       "inputs": [{"file": RAW_F32_PATH, "shape": [..]}, ...]}

Runs the model with tflite_runtime (installed by scripts/install-deps into target/pyvenv) on the
given little-endian float32 inputs, with TFLite's builtin kernels (no delegate) or with its
default XNNPACK delegate, writes output k to DIR/k.f32 and prints one JSON line listing the
outputs' names and shapes in the interpreter's order.
"""

import json
import os
import sys

import numpy as np
import tflite_runtime
import tflite_runtime.interpreter as tfl


def main():
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    if spec["kernels"] == "builtin":
        resolver = tfl.OpResolverType.BUILTIN_WITHOUT_DEFAULT_DELEGATES
    elif spec["kernels"] == "xnnpack":
        resolver = tfl.OpResolverType.AUTO
    else:
        sys.exit(f"unknown kernels {spec['kernels']!r}")
    it = tfl.Interpreter(
        model_path=spec["model"], experimental_op_resolver_type=resolver, num_threads=2
    )
    it.allocate_tensors()
    details = it.get_input_details()
    if len(details) != len(spec["inputs"]):
        sys.exit(f"{len(spec['inputs'])} inputs given, the model takes {len(details)}")
    for d, inp in zip(details, spec["inputs"]):
        x = np.fromfile(inp["file"], dtype="<f4").reshape(inp["shape"])
        if list(d["shape"]) != list(x.shape) or d["dtype"] != np.float32:
            sys.exit(f"input {d['name']}: model wants {d['shape']} {d['dtype']}, got {x.shape}")
        it.set_tensor(d["index"], x)
    it.invoke()
    outs = []
    for k, d in enumerate(it.get_output_details()):
        y = it.get_tensor(d["index"]).astype("<f4")
        y.tofile(os.path.join(spec["out_dir"], f"{k}.f32"))
        outs.append({"name": d["name"], "shape": [int(s) for s in y.shape]})
    print(json.dumps({"runtime": tflite_runtime.__version__, "outputs": outs}))


if __name__ == "__main__":
    main()
