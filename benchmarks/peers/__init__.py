"""The same finger in peer codes (MuJoCo, soromox), importable from the repository root as
``benchmarks.peers.mujoco_finger`` and ``benchmarks.peers.soromox_finger``; see ``NOTES.md``."""
