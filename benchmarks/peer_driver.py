"""Run one of RSSDA's ``benchmarks/sdec_*.py`` scripts in ``decentralized_RSMAA`` mode.

Usage (under the peer's own Python; this file imports nothing of decpomdp)::

    python benchmarks/peer_driver.py RSSDA_CHECKOUT SCRIPT HORIZON [MAXIT [Q_DEPTH [ALPHA]]]

``SCRIPT`` is ``sdec_tiger``, ``sdec_mars`` or ``sdec_box``. The driver does what
``python RSSDA_CHECKOUT/benchmarks/SCRIPT.py HORIZON`` does with the script's
``TRIGGER_MODE`` set to ``"decentralized_RSMAA"`` and every other constant at its
default: it imports the script from the checkout as a module (its own ``__file__``, so
it finds its data files and puts the checkout's folders on ``sys.path`` as it always
does), sets that one constant, builds the script's config from ``sys.argv = [script,
HORIZON]`` and calls the script's ``run_*_decentralized_rsmaa(config)``, which builds
RS-MAA* (``baselines/decPOMDP.py``) with the script's settings and solves. The peer's
files are read, never written. Everything the script prints is printed; then one last
line, ``PEER_RESULT {"value": ...}``, gives the value the script returned in full
precision (the script itself prints 4-5 decimals), or ``"MO"`` where the peer's own
memory limit stopped it.

``MAXIT``, ``Q_DEPTH`` and ``ALPHA`` (optional, the script's own further arguments, in its
order) change the settings that its command line changes: the pops a recursive
sub-search may make (default 200), the first depth at which the heuristics constrained by
the policy below a history are kept (default 3: a larger value turns them off on shorter
horizons) and the early stop of a sub-search (default 0.2). ``benchmarks/peer.py`` passes
none of them: the peer at its defaults.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

#: The peer's scripts: the config class and the decentralized_RSMAA entry point of each.
SCRIPTS = {
    "sdec_tiger": ("TigerConfig", "run_tiger_decentralized_rsmaa"),
    "sdec_mars": ("MarsConfig", "run_mars_decentralized_rsmaa"),
    "sdec_box": ("BoxConfig", "run_box_decentralized_rsmaa"),
}


def main(argv: list[str]) -> int:
    checkout, script, horizon = Path(argv[0]), argv[1], int(argv[2])
    settings = argv[3:6]  # MAXIT, Q_DEPTH, ALPHA: the script's further arguments
    config_class, entry = SCRIPTS[script]
    path = checkout / "benchmarks" / f"{script}.py"
    spec = importlib.util.spec_from_file_location(script, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.TRIGGER_MODE = "decentralized_RSMAA"  # the one constant changed
    # the script's own command line: SCRIPT.py HORIZON [MAXIT [Q_DEPTH [ALPHA]]]
    sys.argv = [str(path), str(horizon), *settings]
    config = getattr(module, config_class)()
    print("Running in DECENTRALIZED mode (RS-MAA* via decPOMDP.py)")  # as the script's main
    value = getattr(module, entry)(config)
    out = value if isinstance(value, str) else float(value)
    print("PEER_RESULT " + json.dumps({"value": out}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
