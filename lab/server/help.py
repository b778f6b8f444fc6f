"""The "How to read this" text of the page."""

HELP_MARKDOWN = """
### How to read this

**The room.** The 3D view shows the scene; the red ball with its frustum is the robot and
what its camera sees (the red ball floating above the walls marks where it is). The blue \
line is where it has been, the orange line the path the
planner is following to the current goal (orange ball).

**The goal grid.** The floor is divided into G x G goal cells. At every decision the agent
picks one cell; the robot then drives towards its centre for up to 25 low-level steps.
*Click a cell* to pick it yourself: the agent still searches, and its own choice is shown
as a purple ball, so you can compare.

**The heatmap.** How often the tree search visited each goal cell from the root (red = most).
MCTS spends its simulations where it expects the most new coverage; the most visited cell is
usually the one chosen. Grey cells cannot be reached.

**The two maps.** *Ground truth* is the real room (light = explorable floor, dark = obstacle,
bright = already seen). The *sensor map* is what the robot has built from its depth camera.
The *predicted map* is what the agent's learned model (the SLAM head, decoded from its hidden
state) believes. The hidden state carries the robot's own map at full resolution beside its
learnt features, so the head starts from what the robot has seen and corrects it; deeper in
the tree the model rewrites that map as it imagines the robot moving. Switch the floor
overlay under *Display*.

**The tree.** Each dot is a node of the last search: the root on top, then the goal cells it
tried, then what it imagined doing next. Size = visits, colour = Q (expected return). Walk
down a branch: *Child* lists the current node's children, most visited first; *Best child*
follows the search's favourite line, *Up* and *Root* go back, *Jump to node* goes anywhere.
The images show the map and pose the last nodes of the branch *imagine* (the orange square is
the goal cell that led there): the model's dream of the future, and how it changes a step
deeper. Pause first: every decision makes a new tree.

**Coverage.** Explored and explorable floor in m^2 and as a share of the room; the curve is
sampled every 25 steps. An episode ends after 1000 steps.

**Drive it yourself.** *W Forward* (0.25 m), *A Left* and *D Right* (10 deg turns) move the
robot one step; watch the sensor map grow.

**Train.** *Start training* runs NTS training in the background; the robot keeps acting with
the newest parameters. Loss and coverage curves update as it learns.

**Who can connect.** Everyone who opens this page drives the same session. `lab serve` binds
this machine only (127.0.0.1) unless `--host` says otherwise; then every request must carry
a token, a random one in the URL it printed or your own from `--token TOKEN` (which loopback
then requires too). Share the whole URL, `?token=...` included, with whoever should drive
it. Pages from other sites cannot connect.
"""
