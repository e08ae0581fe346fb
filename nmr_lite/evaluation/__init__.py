"""The metrics of the paper's tables and the benchmark that fills them."""
