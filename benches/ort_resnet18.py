"""A bare ResNet-18 (batch norm folded, random weights) under ONNX Runtime's CPU provider, batch 1:
the reference `dqgat bench infer`'s "BEV encoder alone" table is compared with (docs/BENCHMARKS.md).

Not part of the build or the tests. Run it in a throw-away virtual environment:

    python3 -m venv /tmp/ort && /tmp/ort/bin/pip install onnxruntime onnx numpy
    /tmp/ort/bin/python benches/ort_resnet18.py --height 200 --width 280 --threads 2
"""
import argparse
import time

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper


def resnet18(height, width, rng):
    nodes, inits, count = [], [], [0]

    def fresh(prefix):
        count[0] += 1
        return f"{prefix}{count[0]}"

    def conv(x, c_in, c_out, k, stride, pad, relu=True):
        w, b, y = fresh("w"), fresh("b"), fresh("conv")
        scale = np.sqrt(2.0 / (c_in * k * k))
        inits.append(numpy_helper.from_array((rng.standard_normal((c_out, c_in, k, k)) * scale).astype(np.float32), w))
        inits.append(numpy_helper.from_array(np.zeros(c_out, np.float32), b))
        nodes.append(helper.make_node("Conv", [x, w, b], [y], kernel_shape=[k, k], strides=[stride] * 2, pads=[pad] * 4))
        if not relu:
            return y
        r = fresh("relu")
        nodes.append(helper.make_node("Relu", [y], [r]))
        return r

    def block(x, c_in, c_out, stride):
        y = conv(conv(x, c_in, c_out, 3, stride, 1), c_out, c_out, 3, 1, 1, relu=False)
        skip = conv(x, c_in, c_out, 1, stride, 0, relu=False) if stride != 1 or c_in != c_out else x
        a, r = fresh("add"), fresh("relu")
        nodes.append(helper.make_node("Add", [y, skip], [a]))
        nodes.append(helper.make_node("Relu", [a], [r]))
        return r

    x = conv("x", 3, 64, 7, 2, 3)
    pooled = fresh("pool")
    nodes.append(helper.make_node("MaxPool", [x], [pooled], kernel_shape=[3, 3], strides=[2, 2], pads=[1] * 4))
    x, c_in = pooled, 64
    for c_out, stride in [(64, 1), (128, 2), (256, 2), (512, 2)]:
        x = block(block(x, c_in, c_out, stride), c_out, c_out, 1)
        c_in = c_out
    z = fresh("z")
    nodes.append(helper.make_node("GlobalAveragePool", [x], [z]))
    graph = helper.make_graph(
        nodes,
        "resnet18",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 3, height, width])],
        [helper.make_tensor_value_info(z, TensorProto.FLOAT, None)],
        inits,
    )
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--height", type=int, default=200)
    ap.add_argument("--width", type=int, default=280)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=3.0)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    options = ort.SessionOptions()
    options.intra_op_num_threads = a.threads
    options.inter_op_num_threads = 1
    model = resnet18(a.height, a.width, rng).SerializeToString()
    session = ort.InferenceSession(model, options, providers=["CPUExecutionProvider"])
    x = rng.standard_normal((1, 3, a.height, a.width)).astype(np.float32)
    for _ in range(5):
        session.run(None, {"x": x})
    times, end = [], time.time() + a.seconds
    while time.time() < end or len(times) < 5:
        t = time.perf_counter()
        session.run(None, {"x": x})
        times.append(time.perf_counter() - t)
    times.sort()
    print(
        f"ONNX Runtime {ort.__version__}, ResNet-18 1x3x{a.height}x{a.width}, {a.threads} threads: "
        f"median {1 / times[len(times) // 2]:.1f} Hz, fastest call {1 / times[0]:.1f} Hz ({len(times)} calls)"
    )


if __name__ == "__main__":
    main()
