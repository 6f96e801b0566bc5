"""Looking inside a run: replay any world from its seed, read what SINS learned."""
