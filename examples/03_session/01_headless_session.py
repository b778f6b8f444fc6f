"""Drive the lab without a browser: step the agent, pick a goal by hand, read the tree.

`lab.Session` is the object the web page drives; everything the page does, this does too.

    .venv/bin/python examples/03_session/01_headless_session.py
"""

from __future__ import annotations

import lab


def main(decisions: int = 5) -> None:
    session = lab.Session("cosy-flat", seed=0)  # the shipped NTS agent (frontier if none)
    print("agent:", session.agent_name, session.agent_note)
    for _ in range(decisions):
        snap = session.step()
        print(
            f"decision -> coverage {snap['coverage_m2']:.1f} m^2 "
            f"({100 * snap['coverage_ratio']:.1f} %)"
        )
    step = session.step(goal=0)  # a goal cell picked by hand; the agent's own choice is kept
    print("hand-picked goal 0; the agent would have chosen", step["agent_action"])
    tree = session.snapshot()["tree"]  # plain arrays: parent, action, visits, value, q, prior
    if tree is not None:
        print("root visits:", int(tree["visits"][0]), "nodes:", len(tree["visits"]))
        imagined = session.decode(1)  # what the first child imagines
        print("imagined pose:", imagined["pose"])
    session.close()


if __name__ == "__main__":
    main()
