"""``decpomdp info PROBLEM``: the sizes of a model."""

from __future__ import annotations

import argparse

from decpomdp.commands._common import add_command, print_json
from decpomdp.problems import available, load


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(
        sub, "info", run,
        help="print a model's agents, states, actions, observations and discount",
        description="""Print the sizes of a model. PROBLEM is a bundled name or a path; with
        --list (or no PROBLEM) list the bundled problems.""",
    )
    p.add_argument(
        "problem", metavar="PROBLEM", nargs="?", help="bundled name or path to a model file"
    )
    p.add_argument("--list", action="store_true", help="list the bundled problem names")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def describe(model) -> dict:
    """The ``info`` record of a model (the keys of ``decpomdp info --json``).

    Sizes come from the model's own properties, so a factored model
    (``robot-grid:agents=16``, more than 10^15 joint states) is never flattened;
    TI models add their local state counts, ``robot-grid`` the most robots any
    robot can meet (``max_neighbours``).
    """
    record = {
        "name": model.name,
        "agents": model.n_agents,
        "states": model.n_states,
        "actions": list(model.n_actions),
        "observations": list(model.n_observations),
        "joint_actions": model.n_joint_actions,
        "joint_observations": model.n_joint_observations,
        "discount": model.discount,
        "transition_independent": model.is_transition_independent,
    }
    if model.is_transition_independent:
        record["local_states"] = list(model.n_local_states)
    if hasattr(model, "neighbours"):
        record["max_neighbours"] = max((len(nb) for nb in model.neighbours), default=0)
    return record


def run(args: argparse.Namespace) -> int:
    if args.list or args.problem is None:
        names = available()
        if args.json:
            print_json({"problems": names})
        else:
            print("\n".join(names))
        return 0
    record = describe(load(args.problem))
    if args.json:
        print_json(record)
        return 0
    print(f"problem              {record['name']}")
    print(f"agents               {record['agents']}")
    print(f"states (joint)       {record['states']}")
    print(f"actions per agent    {record['actions']}  (joint: {record['joint_actions']})")
    print(f"observations         {record['observations']}  (joint: {record['joint_observations']})")
    print(f"discount             {record['discount']:g}")
    print(f"transition-independent  {'yes' if record['transition_independent'] else 'no'}")
    if "local_states" in record:
        print(f"local states         {record['local_states']}")
    if "max_neighbours" in record:
        print(f"robots one can meet  at most {record['max_neighbours']}")
    return 0
