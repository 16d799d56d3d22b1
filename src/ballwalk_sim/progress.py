"""Progress bars on stderr (tqdm), so stdout stays clean for --json."""

from __future__ import annotations

import sys
from collections.abc import Iterable
from typing import Any

from tqdm import tqdm


def progress(iterable: Iterable, **kwargs: Any) -> tqdm:
    """tqdm progress on stderr (disabled when stderr is not a terminal unless forced)."""
    kwargs.setdefault("file", sys.stderr)
    kwargs.setdefault("disable", None)
    kwargs.setdefault("leave", False)
    return tqdm(iterable, **kwargs)
