"""Read a TOML file that ships with the package, or one the user names by path.

The benchmark suites (``optimizers/suites``) and the PPO hyperparameters
(``optimizers/hyperparams``) are both found this way: a bare name picks the packaged file,
anything else is a path. The error of a missing or malformed file names the file.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ua_env.scenario import tomllib

__all__ = ["read_packaged_toml"]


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
        text, source = packaged.read_text(encoding="utf-8"), f"{what} {text_name!r}"
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise FileNotFoundError(f"no {what} named {text_name!r} and no such file")
        text, source = path.read_text(encoding="utf-8"), str(path)
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{source} is not valid TOML: {exc}") from None
