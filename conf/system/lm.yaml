# select Learning Momentum, a peer of SINS, for single runs; its settings are under lm (D45)
name: lm
