"""Collision groups, as contype/conaffinity bit masks, and a geom's contact attributes.

MuJoCo collides two geoms when (contype_a & conaffinity_b) or (contype_b & conaffinity_a).
The carried adapter touches everything; the robot touches the adapter and the environment
but not itself (the two arms never meet in this task); the environment (floor, peg adapter)
touches the other two and itself, so a free peg adapter rests on the floor (MuJoCo never
collides two geoms that are both fixed to the world, so a welded one costs nothing).
"""
OBJECT_BIT, ENV_BIT, ROBOT_BIT = 1, 2, 4

OBJECT = dict(contype=OBJECT_BIT, conaffinity=OBJECT_BIT | ENV_BIT | ROBOT_BIT)
ENVIRONMENT = dict(contype=ENV_BIT, conaffinity=OBJECT_BIT | ENV_BIT | ROBOT_BIT)
ROBOT = dict(contype=ROBOT_BIT, conaffinity=OBJECT_BIT | ENV_BIT)
VISUAL = dict(contype=0, conaffinity=0)


def contact_attributes(contact) -> dict:
    """MJCF geom attributes of a `ContactConfig`."""
    return dict(friction=list(contact.friction), condim=contact.condim,
                solref=list(contact.solref), solimp=list(contact.solimp))
