"""matplotlib.pyplot loaded on first use, not when pymdp is imported.

``pymdp.utils`` (which every pymdp module the agent uses imports) imports matplotlib's
pyplot at module level for plotting helpers the agent never calls: 0.3-0.5 s of CPU in
every run, sweep worker and test process. ``install()`` puts a one-shot finder on
``sys.meta_path`` that hands the next import of ``matplotlib.pyplot`` to the standard
library's ``importlib.util.LazyLoader``: the module object exists at once, its code runs on
the first attribute anyone reads (``plt.figure``, ``matplotlib.use`` switching backends,
cosim's figures). Nothing changes where pyplot was imported before the agent.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys

MODULE = "matplotlib.pyplot"


class _DeferredPyplotFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name != MODULE:
            return None
        sys.meta_path.remove(self)  # once: the lookup below goes through the ordinary finders
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        spec.loader = importlib.util.LazyLoader(spec.loader)
        return spec


def install() -> None:
    """Defer the next import of matplotlib.pyplot, unless it is imported already or deferred."""
    if MODULE in sys.modules or any(isinstance(finder, _DeferredPyplotFinder) for finder in sys.meta_path):
        return
    sys.meta_path.insert(0, _DeferredPyplotFinder())
