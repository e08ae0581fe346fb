"""Training and test data: SSP, training pairs and batches, procedural and real meshes, the data_small recipe."""
