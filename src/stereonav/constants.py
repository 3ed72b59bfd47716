"""Key names shared by the environment, the dataset and the models.

One place for the strings, so that an observation dict, an HDF5 group and a training batch
all speak the same language.
"""

# Observation / batch keys.
LEFT = "left"  # (H, W, 3) uint8, left (reference) camera RGB
RIGHT = "right"  # (H, W, 3) uint8, right camera RGB
DEPTH = "depth"  # (H, W) float32, metric depth along the optical axis of the left camera
VOXELS = "voxels"  # (X, Y, Z) uint8 {0, 1}, robot-centric ground-truth occupancy (GridSpec)
GOAL = "goal"  # (3,) float32, (d, cos θ, sin θ) in the robot frame
ACTION = "action"  # (2,) float32, (v, ω)
POSE = "pose"  # (3,) float32, (x, y, yaw) in the world frame
ODOMETRY = "odometry"  # (3,) float32, (x, y, yaw) in the frame of the episode's start pose
WAYPOINT = "waypoint"  # (3,) float32, (d, cos θ, sin θ) of the guidance waypoint in the robot frame

# Splits.
SEEN = "seen"
NOVEL = "novel"
ALL = "all"
SPLITS = (SEEN, NOVEL, ALL)
"""The scene splits results are reported over: the seen scenes, the novel ones, and both pooled."""
TRAIN = "train"
VAL = "val"

# The methods themselves are registered in stereonav.methods (one module each).
# ``planner`` is the classical reference (no learning) on one of these voxel sources; its results
# are recorded and reported as ``planner-<source>`` (stereonav.navigation.planner_agent).
PLANNER_PERCEPTIONS = ("gt", "sgbm", "snn")
# What a policy reads besides the goal: nothing (the paper) or a path waypoint (stereonav.expert.guidance).
GUIDANCES = ("none", "waypoint")
# What a waypoint guide maps: the agent's own voxels (deployment), the environment's ground-truth
# ones (an oracle ablation: the policy still reads its own perception, so the difference is what the
# perception costs the guide), OpenCV SGBM's from the same stereo pair (a hybrid: no learning in
# the map), or the agent's own and SGBM's together (hybrids, docs/models.md): per frame only the voxels
# both hold (agree), two fused maps and A* on the cells both hold (agree-map), or two fused maps and
# SGBM's path only while the own map has none (sgbm-fallback); or, with no SGBM, a second map of the
# agent's own voxels at the stricter STRICT_FALLBACK_THRESHOLD whose path leads only while the own
# map has none (strict-fallback); or the agent's own voxels less those SGBM's disparity sees through
# (sgbm-carve: free-space evidence only, it never adds a voxel), and that carved map with SGBM's path
# where it has none (sgbm-carve-fallback), or the carved voxels together with SGBM's in one map, with
# the same fallback (sgbm-union-fallback), or with only SGBM's voxels in columns within
# NEAR_UNION_MAX_RANGE of the camera (sgbm-near-union-fallback). eval --guide-voxels.
GUIDE_VOXELS = ("own", "ground-truth", "sgbm", "agree", "agree-map", "sgbm-fallback", "strict-fallback",
                "sgbm-carve", "sgbm-carve-fallback", "sgbm-union-fallback", "sgbm-near-union-fallback")
# The guides whose own map is carved by SGBM's free space (LearnedAgent._carve).
CARVED_GUIDE_VOXELS = ("sgbm-carve", "sgbm-carve-fallback", "sgbm-union-fallback", "sgbm-near-union-fallback")
# Metres on the floor from the camera beyond which sgbm-near-union-fallback leaves SGBM's voxels out of
# its union: SGBM's false obstacle columns grow with range, most of them past 2 m (docs/models.md).
NEAR_UNION_MAX_RANGE = 2.0
# The probability above which strict-fallback's second map holds a predicted voxel (the own map: the
# guide's occupancy_threshold, 0.5); 0.7 was the best single threshold in new scenes (docs/models.md).
STRICT_FALLBACK_THRESHOLD = 0.7
# Those a guide can map off the simulator (every one but the ground truth): demo and benchmark choices.
DEPLOYABLE_GUIDE_VOXELS = tuple(g for g in GUIDE_VOXELS if g != "ground-truth")
# The formats `stereonav export` writes (which methods it can export: MethodSpec.exportable).
EXPORT_FORMATS = ("onnx",)
