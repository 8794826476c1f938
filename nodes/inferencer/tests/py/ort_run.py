#!/usr/bin/env python3
"""Runs MODEL.onnx (checked by onnx.checker when onnx is installed) on a raw little-endian f32
input file, one thread; prints the `probabilities` output as a JSON list."""
import json, sys
import numpy as np
import onnxruntime as ort

try:
    import onnx
    onnx.checker.check_model(onnx.load(sys.argv[1]), full_check=True)
except ImportError:
    pass
opts = ort.SessionOptions(); opts.intra_op_num_threads = 1; opts.inter_op_num_threads = 1
sess = ort.InferenceSession(sys.argv[1], opts, providers=["CPUExecutionProvider"])
inp = sess.get_inputs()[0]
x = np.fromfile(sys.argv[2], dtype="<f4").reshape(inp.shape)
(out,) = sess.run(["probabilities"], {inp.name: x})
print(json.dumps([float(v) for v in out.reshape(-1)]))
