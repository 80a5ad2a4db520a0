backends: [csv]
project: bimanual
