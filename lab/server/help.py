"""The "How to read this" text of the page.

The colour keys are built from the renderer's own constants (`lab.server.render`), so the key
cannot drift from what the page draws; each colour is written as inline code, which viser's
markdown shows with a colour chip.
"""

from lab.server import render


def color_key(rows: tuple[tuple[tuple[int, ...], str], ...]) -> str:
    """A markdown table: one ``(rgb, meaning)`` per row, the colour as ``#rrggbb``."""
    lines = ["| colour | means |", "|---|---|"]
    lines += [f"| `{render.hex_color(rgb)}` | {meaning} |" for rgb, meaning in rows]
    return "\n".join(lines)


def lane_key() -> str:
    """Which colour is which race lane."""
    rows = tuple(
        (rgb, f"Agent {label} ({word}): its robot, pin, path, goal, curve and map")
        for label, rgb, word in zip("AB", render.LANE_RGB, render.LANE_NAMES)
    )
    return color_key(rows)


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
usually the one chosen. Grey cells cannot be reached. Cells the search never tried stay clear.

@HEATMAP_KEY@

**The two maps.** *Ground truth* is the real room (light = explorable floor, dark = obstacle,
bright = already seen). The *sensor map* is what the robot has built from its depth camera.
The *predicted map* is what the agent's learned model (the SLAM head, decoded from its hidden
state) believes. The hidden state carries the robot's own map at full resolution beside its
learnt features, so the head starts from what the robot has seen and corrects it; deeper in
the tree the model rewrites that map as it imagines the robot moving. Switch the floor
overlay under *Display*: the overlay lies under the walls it maps, north up as in the 2-D
panels, so the robot's dot on it sits under the robot.

@OVERLAY_KEY@

In the 3D view:

@SCENE_KEY@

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

**Race.** Two agents explore the same scene from the same seed, each in its own episode.
Choose *Agent A* and *Agent B* (or a checkpoint file for B), and the *Lockstep*: by *step*
(the robot behind in env steps decides next, so both have driven about as far) or by
*decision* (one decision each per tick). *Start race*, then *Step race* or *Run race*;
*End race* goes back to the live episode. Each agent keeps one colour on the whole page:

@LANE_KEY@

**The two learned agents.** `ans` (Active Neural SLAM's global policy, trained by PPO) is a
policy that reacts: one pass of a conv network over the robot's map picks the next goal cell,
with no look-ahead. NTS is a search that imagines: before it commits, its tree search rolls a
learned model of the map and pose forward over several goals and picks the branch whose
imagined coverage is highest.

When both episodes end, the verdict compares them on three counts, each with its winner:
the coverage at the end (step 1000), at the middle (step 500), and `auc_ratio` (coverage
averaged over the episode: how early the floor was seen).

**Replay.** With *Record episodes* on, every finished episode is saved under
`LAB_HOME/recordings`. *Open recording* shows it: the 3D view, the maps, the curve and the
Tree tab all show the recorded decision; the *Decision* slider scrubs, *Play* and *Pause
replay* step through it, and *Back to live* returns to the live episode (stepping is refused
while replaying). The camera stays where it is between live and replay.

**Export.** In the Replay tab, *Download as HTML* writes the open recording as one file that
plays offline in any browser (`lab export RECORDING --out FILE.html` does the same from the
command line). It shows the room with the robot driving its recorded path, the ground-truth
and sensor maps after each decision beside the room, and the coverage curve growing below
them; viser's timeline at the bottom plays, pauses (space) and scrubs.

**Train.** *Start training* trains the chosen *Agent* in the background: NTS by the *Config*
preset, or ANS's global policy by PPO (one recipe, so *Config* is NTS's only); the robot
keeps acting with the newest parameters. Pause, resume or stop it; loss and coverage curves
update as it learns.

**Who can connect.** Everyone who opens this page drives the same session. `lab serve` binds
this machine only (127.0.0.1) unless `--host` says otherwise; then every request must carry
a token, a random one in the URL it printed or your own from `--token TOKEN` (which loopback
then requires too). Share the whole URL, `?token=...` included, with whoever should drive
it. Pages from other sites cannot connect.
"""
HELP_MARKDOWN = (
    HELP_MARKDOWN.replace("@OVERLAY_KEY@", color_key(render.OVERLAY_KEY))
    .replace("@SCENE_KEY@", color_key(render.SCENE_KEY))
    .replace("@HEATMAP_KEY@", color_key(render.HEATMAP_KEY))
    .replace("@LANE_KEY@", lane_key())
)
