"""Collision groups, as contype/conaffinity bit masks.

MuJoCo collides two geoms when (contype_a & conaffinity_b) or (contype_b & conaffinity_a).
The carried adapter touches everything; the robot touches the adapter and the environment
but not itself (the two arms never meet in this task); the static environment (floor, peg
adapter) touches the other two.
"""
OBJECT_BIT, ENV_BIT, ROBOT_BIT = 1, 2, 4

OBJECT = dict(contype=OBJECT_BIT, conaffinity=OBJECT_BIT | ENV_BIT | ROBOT_BIT)
ENVIRONMENT = dict(contype=ENV_BIT, conaffinity=OBJECT_BIT | ROBOT_BIT)
ROBOT = dict(contype=ROBOT_BIT, conaffinity=OBJECT_BIT | ENV_BIT)
VISUAL = dict(contype=0, conaffinity=0)
