# the frozen learner (SINS with sins.learning=false); defined by experiment set2 under systems.sins_frozen
name: sins_frozen
