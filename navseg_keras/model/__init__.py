"""The networks: layers (the paper's blocks, ENet's bottlenecks, unpooling), the builders with
their layout tables and registry, complexity counts, loading, and the Keras predictor."""
