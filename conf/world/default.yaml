# Random worlds, section 3.1 (calibrated: docs/calibration.md)
# clutter level of single runs (0.15 and 0.5 in the paper)
clutter: 0.15
# how clutter turns into covered area: occupied_over_free (covered = c/(1+c)) or occupied_over_total (D16)
clutter_definition: occupied_over_free
# world size [u]
width: 45.0
height: 45.0
# Euclidean start-goal distance [u] (the paper's numbers imply about 40)
start_goal_distance: 40.0
# start and goal keep at least this distance from the world's edge [u]
border: 2.0
# obstacle surfaces keep at least this distance from the start and the goal [u]
start_goal_clearance: 1.0
# obstacle radius range [u]
radius_min: 2.0
radius_max: 5.0
# may obstacles overlap (MissionLab's builder allows it)
allow_overlap: true
# failed placements before the generator gives up and records the clutter reached
max_attempts: 10000
# add the columns shortest_distance (the true shortest collision-free start-goal path around the
# obstacles, inf when the goal is enclosed; sins_cli/kernels/shortest.py) and actual_shortest_ratio
# (distance / shortest_distance); false leaves them NaN. Costs ~0.01-0.05 ms per default world.
shortest_path: true
# with shortest_path, a world of more obstacles than this is refused before the run, with one line
# (the shortest path's time grows as n^3 and its worst-case memory as n^2: 1,000 obstacles take
# seconds and at most 1.3 GB; D42). It never changes a result, so it is not part of the config hash.
shortest_max_obstacles: 1000
# a world file to use instead of random worlds (JSON, see sins_cli/model/world.py)
file: null
# a world suite run as one sequence (a directory of world files, a glob, or a text file listing
# them; sins_cli/model/suites.py); `worlds` defaults to the suite's size
suite: null
# name: the suite's files in name order; shuffle: a new seeded order per replication
suite_order: name
