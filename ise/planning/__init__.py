"""Planning modules of design §2: retrieval, refinement, rejection and the replanning loop."""
