"""The map: the Gaussians (`gaussian_map`), their optimiser (`adam`), densification, pruning rules and the
paper's virtual camera view pruning (`view_pruning`)."""
