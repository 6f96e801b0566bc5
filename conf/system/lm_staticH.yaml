# select Learning Momentum started each world from staticH's parameters (SINS's start), a control of the peers
# report; its own settings are under systems.lm_staticH, the rest under lm (D45, D61)
name: lm_staticH
