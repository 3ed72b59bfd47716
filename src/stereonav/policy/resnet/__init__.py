"""ResNet baseline: ResNet-18 on the left RGB image → h_o → the shared policy."""
