# select the bandit without context (bandit.bins=1: one context, plus a world's start), the ablation of the
# contextual bandit's perception; its own settings are under systems.bandit_nocontext
name: bandit_nocontext
