"""Named thresholds, with units. The defaults are the paper's (and its released code's)."""

#: A hand vertex deeper than this inside an object counts as penetrating (metres).
PENETRATION_DEPTH = 0.005
#: A hand vertex inside an object or closer than this to its surface is in contact (metres).
CONTACT_DISTANCE = 0.002
#: Contact matching keeps surface normals within this angle of the predicted one (degrees).
CONTACT_NORMAL_ANGLE = 45.0
