"""Suite-wide setup: headless MuJoCo rendering (``MUJOCO_GL=egl``) unless the caller set
it, in place before any test module imports mujoco (it picks its OpenGL platform at import)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
