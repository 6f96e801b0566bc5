# SINS+ again on its own random stream: the peers experiments (experiment=peers) define
# systems.sins_plus_twin, the null control of SINS+'s paired tests; for single runs use `system=sins_plus`
name: sins_plus_twin
