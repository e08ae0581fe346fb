"""The paper's method, as published: half-edge connectivity, the topology update, the descriptor, the sparse level operators, the network and its loss."""
