"""The learning kernels' switch codes (``sins_cli.kernels.learning``), in a module without numba, so the
config's words for them (``sins_cli.model.names``) are known without compiling or loading a kernel."""

RHO_TEXT = 0         # sins.rho_velocity=text (D8)
RHO_LITERAL = 1      # sins.rho_velocity=literal
WEIGHTS_PRINTED = 0  # sins.reinforce_weights=printed (D10)
WEIGHTS_RECENCY = 1  # sins.reinforce_weights=recency
ALIGN_NEXT = 0       # sins.reinforce_align=next (D11)
ALIGN_PRINTED = 1    # sins.reinforce_align=printed
