# the frozen learner (SINS with sins.learning=false), defined by experiment set2 under systems.sins_frozen;
# for single runs elsewhere use `system=sins sins.learning=false`
name: sins_frozen
