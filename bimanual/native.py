"""The native libraries in the one order that works: torch and TorchRL (which pulls in
triton) before MuJoCo, whose import loads the EGL/OSMesa renderer; the other order segfaults
(Mesa llvmpipe against triton). Every module that imports `mujoco` or `dm_control` imports
this first, so the package itself stays light: `import bimanual.cli` loads neither."""
import torch  # noqa: F401
import torchrl  # noqa: F401
