"""Slim a training checkpoint to bring it back from the GPU machine (<16 MiB): networks in float16
(tensors of >= 1024 elements; normaliser counts and small tensors stay float32), optimiser dropped
(tmp_rsl's runner then loads the networks and starts the optimiser fresh).
usage: python slim.py IN.pt OUT.pt"""

import sys

import torch


def cast(x):
    if torch.is_tensor(x):
        return x.half() if x.is_floating_point() and x.numel() >= 1024 else x
    if isinstance(x, dict):
        return {k: cast(v) for k, v in x.items()}
    return x


d = torch.load(sys.argv[1], weights_only=False, map_location="cpu")
d.pop("optimizer_state_dict", None)
torch.save({k: cast(v) if k.endswith("state_dict") else v for k, v in d.items()}, sys.argv[2])
