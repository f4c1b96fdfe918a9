"""Reads a dqgat checkpoint's weights with Python's `safetensors` package (numpy backend) and prints
every tensor's dtype, shape and sum as JSON, so the Rust test can compare them with its own."""
import json
import sys

from safetensors.numpy import load_file

tensors = load_file(sys.argv[1])
print(json.dumps({name: {"dtype": str(t.dtype), "shape": list(t.shape), "sum": float(t.astype("float64").sum())}
                  for name, t in tensors.items()}))
