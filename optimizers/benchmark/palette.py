"""One colour per leaderboard entry, the same in every figure of a board.

The colours are Okabe and Ito's palette for colour-blind readers ("Color Universal Design",
2008), extended with the darker and lighter members of Paul Tol's "muted" scheme for a
board of more than eight entries. Every registered solver has its own fixed colour
(:data:`SOLVER_COLOURS`, so ``receding`` is the same blue on every board); an entry whose
name has no fixed colour, or a second configuration of a solver (``ga[budget=300]``), takes
the first colour no other entry of the board has, in sorted order of the names. The palette
of a board goes into ``leaderboard.json`` (key ``palette``) and onto the page
(``<script type="application/json" id="palette">``), and every figure draws with it.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["COLOURS", "SOLVER_COLOURS", "board_palette", "marker_of"]

#: Okabe-Ito (without its black, kept for text and reference lines), then Tol's muted.
COLOURS = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442",
           "#882255", "#117733", "#999933", "#332288", "#AA4499", "#44AA99", "#888888")  # fmt: skip

#: The registered solvers' colours: the neighbours of the old figures (constant and
#: ompl-est, rrt and kpiece) far apart.
SOLVER_COLOURS = {"receding": "#0072B2", "ga": "#E69F00", "random": "#009E73",
                  "constant": "#888888", "ompl-rrt": "#D55E00", "ompl-kpiece": "#CC79A7",
                  "ompl-est": "#56B4E9", "mpc": "#882255", "ppo": "#117733"}  # fmt: skip
_MARKERS = "osD^vP*Xph<>"


def board_palette(entries: Iterable[str]) -> dict[str, str]:
    """Entry name -> ``#RRGGBB``, distinct within the board (module docstring)."""
    names = sorted(set(entries))
    palette: dict[str, str] = {}
    for name in names:
        colour = SOLVER_COLOURS.get(name)
        if colour is not None:
            palette[name] = colour
    free = [c for c in COLOURS if c not in palette.values()]
    for i, name in enumerate(n for n in names if n not in palette):
        palette[name] = free[i] if i < len(free) else COLOURS[i % len(COLOURS)]
    return {name: palette[name] for name in names}


def marker_of(name: str, palette: dict[str, str]) -> str:
    """A marker per entry (its place in the palette), for figures where lines overlap."""
    return _MARKERS[list(palette).index(name) % len(_MARKERS)] if name in palette else "o"
