"""Named limits on everything the lab reads from outside: checked *before* the expensive step.

One place for the numbers, so that an importer, the checkpoint loader and the fuzz suite agree
on what "too large" means. The bounds are chosen so that any input that passes them is parsed
within about 10 s and 1.5 GB peak memory on a laptop core (the fuzz suite checks both), while
every real scene (a 50 m x 50 m map at 5 cm, a room mesh of a million triangles) and every
checkpoint the lab writes fits with room to spare. Leaf module: imports nothing from `lab`.
"""

from __future__ import annotations

MIB = 1 << 20

# -- whole files --------------------------------------------------------------------------------
MAX_FILE_BYTES = 200 * MIB  # any single scene file or upload, before it is opened
MAX_YAML_BYTES = 64 * 1024  # a ROS map yaml is a dozen lines
MAX_YAML_DEPTH = 16  # nesting of mappings/sequences in a map yaml
MAX_YAML_SCALAR_CHARS = 1024  # a single yaml scalar (an image name, a number)

# -- images (floor plans, ROS maps, mesh textures) ------------------------------------------------
MAX_IMAGE_PIXELS = 25_000_000  # width * height, e.g. 5000 x 5000
MAX_IMAGE_SIDE = 30_000  # pixels along either side
MAX_DECODED_IMAGE_BYTES = 160 * MIB  # width * height * channels * bytes per sample
MAX_TEXTURE_PIXELS = 16_777_216  # 4096 x 4096

# -- meshes -------------------------------------------------------------------------------------
MAX_MESH_FACES = 1_000_000  # triangles after fan-triangulating polygons
MAX_MESH_VERTICES = 3_000_000
MAX_MESH_SAMPLES = 20_000_000  # surface lattice points over the floor and obstacle band
MESH_SAMPLE_CHUNK = 262_144  # lattice points rasterised at a time (~100 MB of temporaries)

# -- grids (saved scenes, rasterised imports) ---------------------------------------------------
MAX_GRID_CELLS = 1_200_000  # a 50 m x 50 m scene at 5 cm is 1000 x 1000 plus its border
MAX_START_POSES = 1024

# -- archives (zip uploads, .npz scenes and checkpoints) ----------------------------------------
MAX_ZIP_ENTRIES = 64  # a scene zip: a yaml + an image, or a mesh + materials + textures
MAX_ZIP_UNPACKED_BYTES = 256 * MIB  # the sum of the entries' sizes, declared and streamed
MAX_ZIP_NAME_CHARS = 255  # one entry's full name
MAX_ZIP_DEPTH = 8  # folders in an entry's name
MAX_DECODE_RATIO = 1100  # unpacked / packed bytes of one entry (deflate's ceiling is ~1032)
ZIP_READ_CHUNK = 1 * MIB  # entries are decompressed this much at a time
ZIP_METHODS = (0, 8)  # stored, deflated: what zip tools and numpy write

MAX_NPZ_MEMBER_BYTES = 256 * MIB  # one array of a saved scene or checkpoint
MAX_CHECKPOINT_ENTRIES = 4096  # arrays in a checkpoint
MAX_CHECKPOINT_BYTES = 512 * MIB  # all arrays of a checkpoint together
MAX_META_BYTES = 1 * MIB  # the JSON metadata of a scene or checkpoint
MAX_JSON_DEPTH = 32  # nesting of that metadata

# -- recordings ---------------------------------------------------------------------------------
MAX_RECORDING_FRAMES = 5_000  # a 1000-step episode has at most 1001 (a reset, then a step each)
MAX_RECORDING_PATH_POINTS = 1_000_000  # planned and driven path points over all frames
MAX_RECORDING_TREE_NODES = 2_000_000  # search-tree nodes over all frames
MAX_RECORDING_FRAME_SIDE = 1024  # first-person images and maps, pixels or cells a side

# -- runs the CLI and the page start --------------------------------------------------------------
MAX_GOALS = 32  # G of the G x G goal grid: 1024 goal cells
MAX_EPISODES = 1000  # episodes of one `lab eval` or `lab race`
MAX_EPISODE_STEPS = 20_000  # low-level steps of one episode (ANS runs 1000)
MAX_RACE_TICKS = 2 * MAX_EPISODE_STEPS  # lockstep ticks of one race
MAX_NAME_CHARS = 128  # an agent or scene name given to the session
MAX_UPLOAD_MB = MAX_FILE_BYTES / MIB  # `lab serve --max-upload-mb` at most
MAX_UPLOADS_IN_FLIGHT_BYTES = 256 * MIB  # all uploads streaming at once, server-wide

# -- time ---------------------------------------------------------------------------------------
MAX_IMPORT_SECONDS = 10.0  # what the fuzz suite allows any single refusal or import
MAX_IMPORT_RSS_BYTES = 1536 * MIB  # and its peak resident memory
