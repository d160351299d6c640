"""Planning modules of SPEC §2: retrieval, refinement, rejection and the replanning loop."""
