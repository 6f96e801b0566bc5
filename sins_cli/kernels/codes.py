"""The kernels' switch codes (``sins_cli.kernels.learning``, ``selection``, ``memory``), in a module without numba, so the
config's words for them (``sins_cli.model.names``) are known without compiling or loading a kernel."""

RHO_TEXT = 0         # sins.rho_velocity=text (D8)
RHO_LITERAL = 1      # sins.rho_velocity=literal
WEIGHTS_PRINTED = 0  # sins.reinforce_weights=printed (D10)
WEIGHTS_RECENCY = 1  # sins.reinforce_weights=recency
ALIGN_NEXT = 0       # sins.reinforce_align=next (D11)
ALIGN_PRINTED = 1    # sins.reinforce_align=printed
SELECT_SIMILAR = 0    # sins.selection=similar: the paper's most similar case (D90)
SELECT_GOAL = 1       # sins.selection=goal
MEMORY_FLAT = 0       # sins.memory=flat: the paper's scan of every case (D91)
MEMORY_INDEXED = 1    # sins.memory=indexed
MEMORY_APPROXIMATE = 2  # sins.memory=approximate: the best of the matches near E(0), not exact (D94)
MEMORY_COLUMNAR = 3  # sins.memory=columnar: the flat scan laid out position by position (D97, D99)
