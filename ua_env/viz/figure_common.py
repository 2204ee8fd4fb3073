"""What every figure of :mod:`ua_env.viz.plotting` shares: a matplotlib figure without pyplot,
the atomic PNG writer, the colours and the labels of joints, methods and outcomes.

The figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas,
never through :mod:`matplotlib.pyplot`: nothing opens a window, nothing needs a display,
nothing is left in pyplot's list of open figures, and the caller's matplotlib backend is
left alone. matplotlib is imported when a figure is first made.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ua_env.io.atomic import atomic_write

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.figure import Figure

    from ua_env.rollouts.simulate import SimulationResult
    from ua_env.scenarios.definition import Scenario

#: Resolution of the PNG files [dots per inch].
DPI = 120

# One colour per joint (matplotlib's tab10 without its red, which the obstacles own).
JOINT_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")
# One colour per PSC in the switching strip: light enough to print numbers on.
PSC_COLOURS = ("#a6cee3", "#fdbf6f", "#b2df8a", "#cab2d6", "#fb9a99", "#ffff99", "#d9d9d9")
OBSTACLE = "#c83e34"
OBSTACLE_EDGE = "#962822"
DANGER = "#e2963c"
GOAL = "#2ca02c"
START = "#6f6f6f"
TIP = "#ff7f0e"
CLOSEST = "#d62728"
TEXT = "#404040"


# --------------------------------------------------------------------------------------
# matplotlib, without pyplot
# --------------------------------------------------------------------------------------


def new_figure(
    figsize: tuple[float, float], *, dpi: float | None = None, layout: str | None = "constrained"
) -> Figure:
    """A figure on its own Agg canvas (never pyplot's global state), or an ImportError that
    says how to get matplotlib."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise ImportError(
            'matplotlib is needed for ua-env\'s figures; install it with pip install "ua-env[ga]"'
        ) from exc
    figure = Figure(figsize=figsize, dpi=dpi, layout=layout)
    FigureCanvasAgg(figure)
    return figure


def literal_text(name: str) -> str:
    """``name`` (a scenario's, a solver's, a suite id) to be drawn as it is: each ``$``
    escaped, so that matplotlib does not read ``$...$`` in it as mathtext, which draws
    something else or fails at save time (``$\\frac$``)."""
    return str(name).replace("$", "\\$")


def plain_unparsable_math(figure: Figure) -> None:
    """Draw every text of ``figure`` whose ``$...$`` mathtext does not parse as plain text
    (``Text.set_parse_math(False)``): a label built from a name that missed
    :func:`literal_text` then shows as written instead of failing the whole figure."""
    from matplotlib.cbook import is_math_text
    from matplotlib.mathtext import MathTextParser
    from matplotlib.text import Text

    parser = MathTextParser("path")
    for text in figure.findobj(Text):
        content = text.get_text()
        if "$" not in content or not text.get_parse_math():
            continue
        try:
            # matplotlib lays out a text line by line and reads a line as mathtext when it
            # holds an even number of unescaped $; a whole multi-line text handed to the
            # parser would ask it for a glyph of "\n"
            for line in content.split("\n"):
                if is_math_text(line):
                    parser.parse(line)
        except ValueError:
            text.set_parse_math(False)


def save_png(figure: Figure, path: str | Path, dpi: float = DPI, **savefig: Any) -> Path:
    """``figure`` as a PNG at ``path`` (missing folders made), on white, written atomically
    (:mod:`ua_env.io.atomic`); ``savefig`` passes on to matplotlib's ``savefig``. Texts
    whose mathtext does not parse are drawn plain (:func:`plain_unparsable_math`)."""
    plain_unparsable_math(figure)
    path = Path(path)
    if path.parent != Path():
        path.parent.mkdir(parents=True, exist_ok=True)
    options = {"facecolor": "white", **savefig}
    return atomic_write(
        path, lambda handle: figure.savefig(handle, dpi=dpi, format="png", **options)
    )


def joint_colour(i: int) -> str:
    return JOINT_COLOURS[i % len(JOINT_COLOURS)]


def joint_name(scenario: Scenario, i: int) -> str:
    name = f"$q_{{{i}}}$"
    if i in scenario.arm.passive:
        name += " (passive)"
    return name


def method_label(result: SimulationResult) -> str:
    return "VSDM" if result.virtual_force else "CTM (no virtual force)"


def outcome_text(result: SimulationResult) -> str:
    """``completed`` or ``collision at t = 3.42 s``."""
    if result.completed:
        return result.outcome.label
    return f"{result.outcome.label} at t = {result.times[-1]:.2f} s"


def angles_text(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in values) + ")"
