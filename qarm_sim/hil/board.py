"""Opening the arm's board: Quanser's HIL (`quanser.hardware`, from Quanser's SDK) or the twin board.

Quanser's SDK is imported here and nowhere else, only when the real board is asked for; without
it the node says in one line what to install.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from qarm_ros.files import params_file_values
from qarm_sim.hil import channels as ch

BOARDS = (ch.CARD, "twin")
INSTALL = ("Quanser's HIL SDK is not installed (no module quanser.hardware): install the Quanser SDK and its "
           "Python API (https://github.com/quanser/quanser_sdk_linux, then pip install the quanser_api "
           "wheels it ships), or use -p board:=twin")


class BoardError(RuntimeError):
    """The board cannot be opened or used; the message says why, in one line."""


def quanser_hil() -> tuple[Any, type[Exception], int]:
    """Quanser's HIL class, its error class and MAX_STRING_LENGTH; BoardError when the SDK is missing."""
    try:
        from quanser.hardware import HIL, MAX_STRING_LENGTH, HILError  # Quanser's SDK: only for the real board
    except ImportError:
        raise BoardError(INSTALL) from None
    return HIL, HILError, int(MAX_STRING_LENGTH)


def open_board(board: str, identifier: str, twin: Callable[[], Any] | None = None) -> tuple[Any, type[Exception], int]:
    """The opened card (with its error class and options length): `board` qarm_usb, or twin (`twin()` makes
    the twin board)."""
    if board == "twin":
        from qarm_sim.hil import twin_board  # MuJoCo behind the channels; not needed for the real arm

        card = twin() if twin is not None else twin_board.HIL()
        error: type[Exception] = twin_board.HILError
        length = twin_board.MAX_STRING_LENGTH
    elif board == ch.CARD:
        hil, error, length = quanser_hil()
        card = hil()
    else:
        raise BoardError(f"board must be one of {BOARDS}, got {board!r}")
    try:
        card.open(ch.CARD, identifier)
    except error as exc:
        raise BoardError(f"cannot open the {ch.CARD} board {identifier!r}: {message(exc)}") from None
    if hasattr(card, "is_valid") and not card.is_valid():
        raise BoardError(f"the {ch.CARD} board {identifier!r} opened but is not valid")
    return card, error, length


def message(exc: Exception) -> str:
    get = getattr(exc, "get_error_message", None)
    return str(get() if callable(get) else exc).splitlines()[0] if str(exc) or callable(get) else type(exc).__name__


def twin_board_factory(cfg: Mapping[str, Any]) -> Callable[[], Any]:
    """How to make the twin board of a node's parameters: `params_file` (a qarm_sim parameters YAML for the
    twin behind it), `read_error_at_s` and `log` (keep the board's reads and writes)."""
    def make() -> Any:
        from qarm_sim.hil import twin_board  # MuJoCo behind the channels; not needed for the real arm

        path = str(cfg.get("params_file", ""))
        try:
            config = params_file_values(Path(path), "qarm_sim") if path else {}
        except (OSError, ValueError) as exc:
            raise BoardError(f"twin_params_file: {exc}") from None
        return twin_board.HIL(config, log=[] if cfg.get("log") else None,
                              read_error_at_s=float(cfg.get("read_error_at_s", 0.0)))
    return make
