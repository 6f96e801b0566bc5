# select SINS with the paper's future work (goal-directed selection, the indexed memory; section 4, D90-D92) for
# single runs; its own settings are under systems.sins_plus, the rest under sins
name: sins_plus
