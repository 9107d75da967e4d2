"""Named thresholds, with units. The defaults are the paper's (and its released code's)."""

#: A hand vertex deeper than this inside an object counts as penetrating (metres).
PENETRATION_DEPTH = 0.005
#: A hand vertex inside an object or closer than this to its surface is in contact (metres).
CONTACT_DISTANCE = 0.002
#: Contact matching keeps surface normals within this angle of the predicted one (degrees).
CONTACT_NORMAL_ANGLE = 45.0

#: Most engine threads a command line accepts (count): more than this is a typo, not a machine
#: (``--threads 4000`` took minutes just to start its threads); checked by the option parser.
MAX_CLI_THREADS = 256
#: Most worker processes a command line accepts (count), for the same reason.
MAX_CLI_WORKERS = 256

#: A rotation read from a file or given as a pose may depart from orthonormal by this much
#: (largest entry of ``|R^T R - I|``, dimensionless); CAMS writes 17 digits, far below it.
ROTATION_TOLERANCE = 1e-6
#: Most stages a goal file may hold (count): each stage's end is rendered and planned, and a
#: 2000-stage file took minutes; the paper's tasks have two or three.
MAX_GOAL_STAGES = 64
#: Most frames a goal sequence may span, all stages and the start frame together (frames):
#: the longest motion a motion file may hold (MAX_MOTION_FRAMES, below).
MAX_GOAL_FRAMES = 10_000
#: A goal's joint value may lie this far outside the joint's limits and still count as inside
#: (radians): room for the rounding of values written in decimal.
GOAL_JOINT_LIMIT_TOLERANCE = 1e-9
#: In a goal file's ``part_poses`` form, how far a part pose may stray from its joint's
#: constraint (metres for translations, and rotation-matrix entries, dimensionless).
PART_POSE_JOINT_TOLERANCE = 1e-4
#: In the ``part_poses`` form, how far a joint value recovered from the poses may lie outside
#: the joint's limits (radians): the recovery goes through an arctangent of rounded poses.
PART_POSE_LIMIT_TOLERANCE = 1e-6

# Scoring (Pen / Mov / Art): the defaults of cams.metrics.ScoreParams, the paper's values.
# PENETRATION_DEPTH and CONTACT_DISTANCE above are Pen's and the contacts' thresholds.
#: Coulomb friction coefficient of the 4-edge friction pyramids of Mov (dimensionless).
FRICTION = 0.35
#: Object vertices this close above the table rest on it (metres).
TABLE_DISTANCE = 0.005
#: Table contacts sampled per part and frame for Mov (count).
MOV_TABLE_SAMPLES = 20
#: Table pushes sampled per part and frame for Art (count).
ART_TABLE_SAMPLES = 50
#: Points along a hinge that carry the joint's reaction forces in Mov (count).
HINGE_POINTS = 11
#: A Mov frame passes when the NNLS residual, in units of the part's weight, is below this
#: (dimensionless).
MOV_RESIDUAL_THRESHOLD = 0.01
#: An Art frame passes when both parts can be driven past this normalised torque
#: (dimensionless: torque per unit push, divided by the part's mean distance to the axis).
ART_DRIVE_THRESHOLD = 0.3
#: A frame counts for Art when its joint moves more than this to the next frame (radians).
ART_MOVING_ANGLE = 1e-6
#: Frame rate of a motion unless told otherwise (frames per second).
MOTION_FPS = 30.0
#: Gravitational acceleration (metres per second squared).
GRAVITY = 9.81

# Motion files: what one file may ask of the reader before anything large is inflated.
#: Longest motion read or scored (frames; 5.5 minutes at 30 fps). Longer ones are refused with
#: one sentence instead of failing to allocate: scoring keeps the (T, V, 3) hand vertices and
#: the contacts in memory, the rest is computed in chunks of frames (10,000 frames of the
#: built-in hand pressed into a laptop: 1.1 GB above the imports, 30 s on one core).
MAX_MOTION_FRAMES = 10_000
#: Largest uncompressed size a motion file may declare for one array it holds (bytes).
MAX_MOTION_ARRAY_BYTES = 256 * 2**20
#: Largest total uncompressed size of the arrays read from one motion file (bytes).
MAX_MOTION_FILE_BYTES = 1024 * 2**20
#: Most links (parts) a URDF may have (count): CAMS objects have one to a few, and each link
#: costs a mesh read and a BVH; a file with thousands is refused before any mesh is read.
MAX_URDF_LINKS = 256

# The geometry engine (cams.geometry).
#: Most engine threads per usable core (count): cams.geometry.set_num_threads and
#: $CAMS_NUM_THREADS accept 0 to this times the cores of the process's CPU affinity.
MAX_THREADS_PER_CORE = 4
#: A point this close to the surface (metres) takes the surface normal as its signed-distance
#: gradient: (p - closest) / distance would divide by (nearly) zero.
ON_SURFACE_DISTANCE = 1e-12
#: A point whose generalized winding number exceeds this is inside (dimensionless; 1 inside
#: and 0 outside a closed mesh, so the midpoint).
WINDING_NUMBER_INSIDE = 0.5

# Model files (MANO's pickle and npz) and restricted unpickling (cams.io.unpickle): what one
# file may ask of the reader before anything is built.
#: Largest model file or pickle read (bytes); the official MANO_RIGHT.pkl is under 4 MB.
MAX_MODEL_FILE_BYTES = 256 * 2**20
#: Most opcodes a pickle may hold, and most objects its result may hold with every shared
#: reference counted again (count): 303 bytes of dicts that each reference the previous one
#: twice expand to billions. A MANO pickle holds about a thousand.
MAX_PICKLE_OBJECTS = 1_000_000
#: Deepest nesting of a pickle's objects (levels; a container, a call or an object is one
#: level each): MANO's arrays sit about a dozen levels down.
MAX_PICKLE_DEPTH = 100
#: Most values one model array may hold once dense (count; 256 MiB of float64): bounds a
#: sparse matrix's declared shape before it is expanded.
MAX_MODEL_ARRAY_ELEMENTS = 2**25

#: The largest mesh file CAMS reads (bytes); a 1M-triangle binary STL is about 50 MB.
MAX_MESH_FILE_BYTES = 512 * 2**20
