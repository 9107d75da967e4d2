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

# Fitting a hand to targets (cams.fitting).
#: Starting a fit, each anatomical angle is clamped this fraction of its joint's range inside
#: the limits before the logit (dimensionless): a joint on its limit keeps a usable gradient.
FIT_LIMIT_INSET = 0.02
#: Width of the Gaussian that weights a tip segment's vertices by their distance from its
#: closest vertex in the patch attraction (metres; the released FitContact's 2 mm).
FIT_CONTACT_SIGMA = 0.002
#: The penetration term pushes hand vertices out until they are this far outside (metres):
#: small, so a pad pressed onto a surface stays in contact (CONTACT_DISTANCE).
FIT_PENETRATION_MARGIN = 0.0005
#: A finger's pad: tip-segment vertices between these fractions of the way from the distal
#: joint to the fingertip (dimensionless), the palmar side of the distal phalanx below the tip.
FIT_PAD_BAND = (0.35, 0.8)
#: The hand's collision capsules (HandRig.capsules) have this fraction of the skin's median
#: distance from their axes as radius (dimensionless). 1: a fitted fist then has no finger
#: inside the hand by the mesh's own measure (cams.dataset.quality), where 0.8 left 3.5 mm and
#: 0.9 left 2.6 mm (tests/test_fitting_fit.py).
FIT_CAPSULE_SCALE = 1.0
#: The pad point is the mean of this many of the pad band's most palmar vertices (count).
FIT_PAD_VERTICES = 3

# The built-in demonstration dataset (cams.dataset).
#: Largest jitter radius a grasp-mode contact template may ask for (metres): more is another
#: grasp, not the same one placed differently.
GRASP_MAX_REGION = 0.03
#: A template matched onto an instance may land at most this far from where it points
#: (metres); farther, the template does not fit the instance's shape.
GRASP_TEMPLATE_MAX_OFFSET = 0.03
#: A jittered template that lands where no surface of its facing is near (past the bend of a
#: handle) is drawn again this many times before its own position is taken (count).
GRASP_JITTER_DRAWS = 8
#: A mode's palm normal and finger direction may depart from right angles by this much
#: (largest |cosine| between them, dimensionless).
GRASP_PALM_ORTHOGONALITY = 0.1
#: A finger pad's target lies this far inside the surface at its contact point (metres): the
#: fitting's penetration term pushes the skin back out to its margin, and the two settle
#: within the scorer's contact distance of the surface (a target outside left pads 2-3 mm off,
#: not touching by the scorer's 2 mm).
DATASET_PAD_DEPTH = 0.001
#: Human-likeness bounds on a demonstration (cams.dataset.quality, tests/test_dataset_quality.py):
#: the wrist's largest acceleration (m/s^2; a brisk human reach peaks near 5-10) and any of the
#: 21 joints' (m/s^2; the fingers close faster than the wrist moves).
DATASET_MAX_WRIST_ACCELERATION = 15.0
#: See DATASET_MAX_WRIST_ACCELERATION (m/s^2).
DATASET_MAX_JOINT_ACCELERATION = 30.0
#: A touching pad's facing weighs this many times the fits' pad-normal weight (a finger's back
#: in a ring: 1), dimensionless. 4 brought the pads of hooks and pinches within 60 degrees of
#: the surface, where 1 left up to 87 (a pad turned away reaching its point); a tenfold facing
#: weight on every finger, backs included, made fingers in scissor rings lose their grip.
DATASET_PAD_FACING = 4.0
#: Distance of the start hand H0's palm centre from the modes' mean contact point (metres, a
#: range; :func:`cams.dataset.grasp_modes.reach_frame`).
DATASET_REACH = (0.25, 0.40)
#: The palm's centre (the mean of the finger bases) lies this far from the wrist along the
#: straight fingers (metres, the built-in hand at scale 1): a start hand is placed by it.
REACH_PALM_CENTRE = 0.09
#: How far the start hand is turned from the modes' mean palm orientation (degrees, a range).
DATASET_START_TURN = (15.0, 40.0)
#: The reach homes in along the palm's facing direction from this far behind the grasp
#: (metres): the Bezier control point of the wrist's path.
DATASET_APPROACH_BACKOFF = 0.08
#: The penetration term's broad phase keeps the hand vertices within this distance of each
#: part's box (metres) and re-selects them only once some vertex has moved farther: the result
#: is exact, the selection is not redone at every step.
FIT_BROAD_PHASE_SLACK = 0.01

# Magnitudes (objects, goals and the files they come from).
#: Farthest any object vertex, joint origin or root pose may be from the origin (metres):
#: objects sit on a table, so more is a unit mistake or garbage (and squares of 1e300 overflow).
MAX_COORDINATE = 1e3
#: Largest magnitude of any number read from a URDF (dimensionless): scales, angles, positions.
MAX_FILE_NUMBER = 1e6

#: A motion's joint values may pass their joint's limits by this much (radians): captured or
#: imported data rounds; more means the values and the object disagree.
MOTION_JOINT_LIMIT_TOLERANCE = 0.01
#: Adam's averaging factors (gradient, squared gradient) in cams.fitting.fit (dimensionless).
#: torch's default 0.999 remembers the large gradients of the first steps for a thousand steps,
#: so the last millimetres are approached with tiny steps; 0.95 converged tip targets to under
#: 1 mm in 300 steps where 0.999 left 3 mm (tests/test_fitting_fit.py).
FIT_ADAM_BETAS = (0.9, 0.95)

# Mov: parts resting on each other (cams.metrics.physics).
#: A part's vertex within this distance of the other part's surface, outside or inside, rests
#: on it (metres): the table's 5 mm. Deeper vertices are the parts' modelled overlap (a pivot).
PART_CONTACT_DISTANCE = 0.005
#: Part-on-part contacts sampled per ordered pair of parts and frame for Mov, like the table's.
MOV_PART_CONTACT_SAMPLES = 20
#: Part-on-part contacts nearer their joint's axis than this fraction of the two parts' smaller
#: mean vertex distance from it (dimensionless) are the joint's own knuckle, lug or pivot,
#: touching at every angle: they push only along the axis (counted in full they would hold an
#: open lid up). Measured on the generators (laptop, bucket, pliers, scissors, seeds 0-4):
#: resting contacts lie at 0.97-3.2 of it, an open joint's knuckle contacts at 0.04-0.46.
PART_CONTACT_AXIS_CLEARANCE = 0.5

# The CAMS representation (cams.representation), the paper's and its released code's values.
#: A finger's tip segment within this of a part touches it: it has a contact target there, and
#: its contact flag f_c is set (metres).
REPRESENTATION_CONTACT_DISTANCE = 0.01
#: A finger's tip segment within this of a part is near it: its near flag f_n is set (metres).
REPRESENTATION_NEAR_DISTANCE = 0.10
#: Spread of the weights of the tip segment's closest surface points when a contact target is
#: placed (metres): the points within a few millimetres of the closest one decide it.
REPRESENTATION_TARGET_SPREAD = 0.002
#: Finger-embedding samples per stage and part, at evenly spaced and at random normalised times.
REPRESENTATION_TIME_SAMPLES = 10
#: Surface points (with normals) per part in the planner's condition.
REPRESENTATION_SURFACE_POINTS = 2000
#: Stages found from an object's motion (cams.representation.stages): a part whose fastest
#: vertex is slower than this rests (metres per second); an eased stage slows below it only in
#: its first and last few frames.
STAGE_REST_SPEED = 0.01
#: The default built-in dataset (`cams dataset make`): training and test instances per category
#: and sequences per instance (the benchmark's test split is this dataset's).
DATASET_TRAIN_INSTANCES, DATASET_TEST_INSTANCES, DATASET_SEQUENCES = 30, 10, 10
