"""Where Gymnasium finds qarm_ehgo/QArmTrack-v0: the id, its entry point, and the plugin hook.

Gymnasium up to 0.29 loaded third-party environments from the `gymnasium.envs` entry-point group when
it was imported; 1.0 removed that (Farama-Foundation/Arcade-Learning-Environment#487), leaving
`gym.make("module:id")` and importing the registering module first. The package keeps the entry
point (setup.py: `gymnasium.envs`, `qarm_ehgo = ...:register`) and, installed with pip, a one-line
`.pth` that calls `install_hook()` at interpreter start: the hook waits for `gymnasium` to be
imported, then calls `register()`, so `gymnasium.make("qarm_ehgo/QArmTrack-v0")` works in a fresh
interpreter as it did with Gymnasium's plugins. It imports nothing else, and nothing of this package
beyond this module, until Gymnasium is imported; registering imports neither MuJoCo nor the
environment (the entry point is a string, resolved by `make`).
"""

from __future__ import annotations

import sys

TYPE_CHECKING = False  # typing itself costs 9 ms of every interpreter's start in the package's venv
if TYPE_CHECKING:
    from collections.abc import Sequence
    from importlib.machinery import ModuleSpec
    from types import ModuleType
    from typing import Any

ENV_ID = "qarm_ehgo/QArmTrack-v0"
ENTRY_POINT = "ehgo_control.experiment.gym_env:QArmTrackEnv"
HOOKED = "gymnasium"


def register() -> None:
    """Register ENV_ID with Gymnasium (once); the `gymnasium.envs` entry point's function."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT)


class _AfterGymnasium:
    """A meta-path finder that lets the other finders find `gymnasium`, then registers after its body ran."""

    qarm_ehgo_gym = True  # what install_hook recognises it by (a forgotten module's class is another object)

    def find_spec(self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
                  ) -> ModuleSpec | None:
        if fullname != HOOKED:
            return None
        sys.meta_path.remove(self)
        for finder in sys.meta_path:
            find = getattr(finder, "find_spec", None)
            spec = find(fullname, path, target) if find is not None else None
            if spec is not None:
                break
        else:
            return None
        loader: Any = spec.loader
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        exec_module = loader.exec_module

        def exec_then_register(module: ModuleType) -> None:
            exec_module(module)
            try:
                register()
            except Exception as exc:  # a failed registration must not break `import gymnasium`
                import warnings

                warnings.warn(f"qarm_ehgo: could not register {ENV_ID}: {exc}", RuntimeWarning, stacklevel=2)

        loader.exec_module = exec_then_register
        return spec


def install_hook(forget: bool = False) -> None:
    """Register ENV_ID when Gymnasium is imported (at once if it already is); the `.pth` file's call.

    `forget` (the .pth's) takes this module and its packages out of sys.modules again, so that the
    interpreter's later imports of ehgo_control find the copy its sys.path names then (a checkout
    before the installed package), not the one site-packages gave at start.
    """
    if HOOKED in sys.modules:
        register()
    elif not any(getattr(f, "qarm_ehgo_gym", False) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())
    if forget:
        for name in (__name__, __name__.rpartition(".")[0], __name__.partition(".")[0]):
            sys.modules.pop(name, None)
