"""A progress bar on a terminal (tqdm), nothing when output is not a terminal."""
from __future__ import annotations

import sys
from contextlib import contextmanager


@contextmanager
def progress_bar(total: int, desc: str, enabled: bool | None = None):
    """Yields ``update(done, total)``; draws with tqdm only when stderr is a terminal."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        yield lambda done, tot: None
        return
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="step", dynamic_ncols=True, leave=False)

    def update(done, tot):
        bar.n = done
        bar.refresh()

    try:
        yield update
    finally:
        bar.close()
