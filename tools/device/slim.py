"""Slim a training checkpoint to bring it back from the GPU machine (< 16 MiB): every network
state dict through ``tmp_rsl.run_folder.half_weights`` (float16, normaliser statistics float32),
every optimiser state dropped (the runner then loads the networks and starts the optimisers fresh).

usage: python tools/device/slim.py IN.pt OUT.pt
"""

import sys

from tmp_rsl.checkpoints import CheckpointError, atomic_torch_save, load_checkpoint
from tmp_rsl.run_folder import half_weights


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python tools/device/slim.py IN.pt OUT.pt", file=sys.stderr)
        return 2
    try:
        d = load_checkpoint(argv[0], map_location="cpu")
    except CheckpointError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    slim = {k: half_weights(v) if k.endswith("state_dict") else v for k, v in d.items() if "optimizer" not in k}
    atomic_torch_save(slim, argv[1])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
