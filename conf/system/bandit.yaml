# select the contextual bandit, a peer of SINS, for single runs; its settings are under bandit (D46)
name: bandit
