"""Slim a training checkpoint to bring it back from the GPU machine (< 16 MiB): every network
state dict through ``tmp_rsl.teacher.half_weights`` (float16, normaliser statistics float32),
every optimiser state dropped (the runner then loads the networks and starts the optimisers fresh).

usage: python tools/device/slim.py IN.pt OUT.pt
"""

import sys

import torch

from tmp_rsl.teacher import half_weights

d = torch.load(sys.argv[1], weights_only=False, map_location="cpu")
slim = {k: half_weights(v) if k.endswith("state_dict") else v for k, v in d.items() if "optimizer" not in k}
torch.save(slim, sys.argv[2])
