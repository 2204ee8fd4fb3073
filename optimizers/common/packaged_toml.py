"""Read a TOML file that ships with the package, or one the user names by path.

The benchmark suites (``optimizers/benchmark/suites``) are found by name or by path: a name of a
packaged file picks it, anything else is a path. The PPO hyperparameters
(``optimizers/solvers/ppo/hyperparams``) are the packaged file or a path, never a name. Both parse
through :func:`read_toml`, whose error for text that is not TOML names the source.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ua_env.io.text_input import parse_toml, read_text_file

__all__ = ["read_packaged_toml", "read_toml"]


def _parse(text: str, source: str, error: type[Exception]) -> tuple[dict, str]:
    return parse_toml(text, source, error=error), source


def read_toml(
    path: str | Path, *, error: type[Exception] = ValueError, what: str = "file"
) -> tuple[dict, str]:
    """The table of the file ``path`` and ``str(path)`` as its source label.

    A file that cannot be read as UTF-8 text (a directory, a symlink loop, a non-UTF-8
    byte) or text that is not TOML (or nests deeper than
    :data:`ua_env.io.text_input.MAX_NESTING`) raises ``error`` (``ValueError`` by default)
    naming the file; a missing file raises ``FileNotFoundError``.
    """
    return _parse(read_text_file(path, what=what, error=error), str(path), error)


def read_packaged_toml(
    folder: str, name_or_path: str | Path, *, what: str, error: type[Exception] = ValueError
) -> tuple[dict, str]:
    """The table of ``optimizers/<folder>/<name>.toml`` or of the file ``name_or_path``.

    Returns the parsed TOML and a label of its source for later error messages. A name
    that is neither packaged nor a file raises ``FileNotFoundError``; text that is not
    TOML raises ``error`` (``ValueError`` by default) naming the source.
    """
    text_name = str(name_or_path)
    packaged = resources.files("optimizers") / folder / f"{text_name}.toml"
    if packaged.is_file():
        return _parse(packaged.read_text(encoding="utf-8"), f"{what} {text_name!r}", error)
    path = Path(name_or_path)
    if not (path.exists() or path.is_symlink()):
        raise FileNotFoundError(f"no {what} named {text_name!r} and no such file")
    return read_toml(name_or_path, error=error, what=f"{what} file")
