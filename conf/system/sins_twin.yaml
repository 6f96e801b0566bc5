# SINS again on its own random stream (same worlds, same settings), defined by the peers experiments under
# systems.sins_twin: the null control of their paired test; for single runs elsewhere use `system=sins`
name: sins_twin
