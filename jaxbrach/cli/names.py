"""The model and gait names the help texts list, spelled out so that building the parser
(`jaxbrach --help`) imports neither diffrax nor equinox (0.6 s); tests/test_cli.py keeps them
equal to `jaxbrach.MODELS` and `gait.shooting.GAITS`."""

MODEL_NAMES = ("point-mass", "rigid-body", "two-link", "three-link", "five-link")
GAIT_NAMES = ("continuous", "ricochet")
CLUSTER_TIMEOUT_S = 60.0  # --cluster-timeout's default: distributed.join.DEFAULT_TIMEOUT_S
GRID_CHUNK = 64  # simulate --grid batch size: stride.simulation.GRID_CHUNK
