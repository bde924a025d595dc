"""tmp_rsl: Teacher Motion Priors as an rsl-rl extension plugin (torch, tensordict, rsl_rl only).

- ``tmp_rsl.algorithms:TMPStudent``  PPO + discriminator + auxiliary head (the student phase)
- ``tmp_rsl.runners:TMPRunner``      OnPolicyRunner with a frozen teacher, atomic checkpoints
- ``tmp_rsl.teacher``                rebuild a teacher actor from a run folder or checkpoint
- ``tmp_rsl.run_folder``             a run folder's config.json (read, write) and its actor-only pack
- ``tmp_rsl.checkpoints``            safe loading (``weights_only``), atomic saving and pruning of checkpoints
"""

__version__ = "0.1.0"
